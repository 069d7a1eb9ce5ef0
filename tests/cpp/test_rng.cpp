// Rng: reproducible streams, uniform integers, and Poisson readings (Eq. 8).
#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <cstdint>
#include <vector>

#include "plume/rng.hpp"

namespace {

using plume::Rng;

TEST(Rng, SameSeedSameStream) {
  Rng a(12345), b(12345), c(12346);
  int differ = 0;
  for (int i = 0; i < 1000; ++i) {
    const std::uint64_t x = a.next(), y = b.next(), z = c.next();
    ASSERT_EQ(x, y);
    differ += x != z;
  }
  EXPECT_EQ(differ, 1000);
  a.reseed(5);
  b.reseed(5);
  for (int i = 0; i < 100; ++i) {
    ASSERT_EQ(a.poisson(3.5), b.poisson(3.5));
    ASSERT_EQ(a.poisson(40.0), b.poisson(40.0));
    ASSERT_EQ(a.uniform(), b.uniform());
    ASSERT_EQ(a.below(17), b.below(17));
  }
}

TEST(Rng, KnownFirstValues) {
  // splitmix64 from 0: the published first output of the reference implementation.
  EXPECT_EQ(plume::splitmix64(0), 0xe220a8397b1dcdafULL);
  // A reseeded generator restarts its stream.
  Rng a(99);
  const std::uint64_t first = a.next();
  a.next();
  a.reseed(99);
  EXPECT_EQ(a.next(), first);
}

TEST(Rng, UniformInUnitInterval) {
  Rng rng(1);
  double sum = 0, sum_sq = 0;
  const int n = 200000;
  for (int i = 0; i < n; ++i) {
    const double u = rng.uniform();
    ASSERT_GE(u, 0.0);
    ASSERT_LT(u, 1.0);
    sum += u;
    sum_sq += u * u;
  }
  EXPECT_NEAR(sum / n, 0.5, 5 * std::sqrt(1.0 / 12 / n));
  EXPECT_NEAR(sum_sq / n - (sum / n) * (sum / n), 1.0 / 12, 0.002);
}

TEST(Rng, BelowStaysInRangeAndIsUniform) {
  Rng rng(2);
  for (std::uint32_t n : {1u, 2u, 3u, 7u, 10u, 100u, 1u << 31, 0xffffffffu}) {
    for (int i = 0; i < 20000; ++i) ASSERT_LT(rng.below(n), n) << n;
  }
  for (int i = 0; i < 100; ++i) ASSERT_EQ(rng.below(1), 0u);
  // Counts for n = 7 within 5 standard errors of uniform.
  const int n = 7, draws = 140000;
  std::vector<int> count(n, 0);
  for (int i = 0; i < draws; ++i) count[rng.below(n)]++;
  const double expected = double(draws) / n, se = std::sqrt(draws * (1.0 / n) * (1 - 1.0 / n));
  for (int k = 0; k < n; ++k) EXPECT_NEAR(count[k], expected, 5 * se) << k;
  // A large n that is not a power of two: both halves hit about equally (a biased reduction
  // would not).
  const std::uint32_t big = 3000000000u;
  int low = 0;
  for (int i = 0; i < 100000; ++i) low += rng.below(big) < big / 2;
  EXPECT_NEAR(low, 50000, 5 * std::sqrt(100000 * 0.25));
}

TEST(Rng, BetweenIsInclusive) {
  Rng rng(3);
  int seen_lo = 0, seen_hi = 0;
  for (int i = 0; i < 10000; ++i) {
    const int v = rng.between(-2, 4);
    ASSERT_GE(v, -2);
    ASSERT_LE(v, 4);
    seen_lo += v == -2;
    seen_hi += v == 4;
  }
  EXPECT_GT(seen_lo, 1000);
  EXPECT_GT(seen_hi, 1000);
  for (int i = 0; i < 100; ++i) ASSERT_EQ(rng.between(5, 5), 5);
}

double poisson_pmf(double lambda, int k) { return std::exp(-lambda + k * std::log(lambda) - std::lgamma(k + 1.0)); }

class PoissonMoments : public ::testing::TestWithParam<double> {};

TEST_P(PoissonMoments, MeanVarianceAndPmfMatchLambda) {
  const double lambda = GetParam();
  Rng rng(static_cast<std::uint64_t>(lambda * 1000) + 1);
  const int n = 100000;
  double sum = 0, sum_sq = 0;
  std::vector<int> count;
  for (int i = 0; i < n; ++i) {
    const int k = rng.poisson(lambda);
    ASSERT_GE(k, 0);
    if (k >= static_cast<int>(count.size())) count.resize(static_cast<std::size_t>(k) + 1, 0);
    count[static_cast<std::size_t>(k)]++;
    sum += k;
    sum_sq += double(k) * k;
  }
  if (lambda == 0.0) {
    EXPECT_EQ(sum, 0.0);
    return;
  }
  const double mean = sum / n, var = sum_sq / n - mean * mean;
  // Standard errors: mean sqrt(lambda / n); sample variance sqrt((lambda + 2 lambda^2) / n).
  EXPECT_NEAR(mean, lambda, 5 * std::sqrt(lambda / n)) << "lambda " << lambda;
  EXPECT_NEAR(var, lambda, 5 * std::sqrt((lambda + 2 * lambda * lambda) / n)) << "lambda " << lambda;
  // The shape, not only two moments: every count expected at least 100 times within 5 sigma.
  int checked = 0;
  for (int k = 0; k < static_cast<int>(count.size()) + 5; ++k) {
    const double expected = n * poisson_pmf(lambda, k);
    if (expected < 100) continue;
    const int observed = k < static_cast<int>(count.size()) ? count[static_cast<std::size_t>(k)] : 0;
    EXPECT_NEAR(observed, expected, 5 * std::sqrt(expected)) << "lambda " << lambda << " k " << k;
    ++checked;
  }
  EXPECT_GE(checked, 2);
  // Chi-square goodness of fit over bins merged until each expects >= 20 draws (tail included in
  // the last bin); the bound is df + 6 sqrt(2 df), about 6 standard deviations.
  double chi2 = 0, e = 0, o = 0, cumulative = 0;
  int df = 0;
  for (int k = 0; k < static_cast<int>(count.size()) + 1000; ++k) {
    const double pk = poisson_pmf(lambda, k);
    e += n * pk;
    cumulative += pk;
    o += k < static_cast<int>(count.size()) ? count[static_cast<std::size_t>(k)] : 0;
    const double tail = n * (1.0 - cumulative);
    if (e >= 20 && tail >= 20) {
      chi2 += (o - e) * (o - e) / e;
      ++df;
      e = o = 0;
    } else if (e >= 20 && k >= static_cast<int>(count.size())) {
      break;
    }
  }
  e += n * std::max(0.0, 1.0 - cumulative);  // the remaining tail
  chi2 += (o - e) * (o - e) / std::max(e, 1.0);
  EXPECT_LT(chi2, df + 6 * std::sqrt(2.0 * df)) << "lambda " << lambda << " df " << df;
}

TEST(Rng, PoissonAboveTenIsUnbiased) {
  // The PTRS branch with 2 million draws: mean within 5 standard errors (about 0.01 at 25).
  for (double lambda : {10.0, 14.0, 25.0}) {
    Rng rng(static_cast<std::uint64_t>(lambda) + 77);
    const int n = 2000000;
    double sum = 0;
    for (int i = 0; i < n; ++i) sum += rng.poisson(lambda);
    EXPECT_NEAR(sum / n, lambda, 5 * std::sqrt(lambda / n)) << "lambda " << lambda;
  }
}

INSTANTIATE_TEST_SUITE_P(Lambdas, PoissonMoments, ::testing::Values(0.0, 0.05, 0.5, 3.0, 9.9, 10.0, 25.0, 200.0));

TEST(Rng, PoissonOfNonPositiveLambdaIsZero) {
  Rng rng(4);
  for (int i = 0; i < 100; ++i) {
    ASSERT_EQ(rng.poisson(0.0), 0);
    ASSERT_EQ(rng.poisson(-1.0), 0);
  }
}

TEST(Rng, PoissonTinyLambda) {
  // lambda = 1e-6: almost always 0, never negative.
  Rng rng(6);
  int nonzero = 0;
  for (int i = 0; i < 100000; ++i) nonzero += rng.poisson(1e-6) != 0;
  EXPECT_LE(nonzero, 5);
}

}  // namespace
