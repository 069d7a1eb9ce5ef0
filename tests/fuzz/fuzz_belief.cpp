// SourceBelief observe with arbitrary positions and readings, over the exact model or a prior of
// arbitrary hypotheses: an off-grid cell, a negative reading or a bad hypothesis is refused;
// otherwise the belief stays a finite distribution summing to 1, over cells and over hypotheses.
#include <numeric>
#include <stdexcept>
#include <vector>

#include "fuzz_support.hpp"
#include "plume/policies.hpp"

namespace {

void check_distribution(const plume::SourceBelief& belief) {
  double total = 0.0;
  for (const double p : belief.probabilities()) {
    FUZZ_CHECK(std::isfinite(p) && p >= 0.0);
    total += p;
  }
  FUZZ_CHECK(std::fabs(total - 1.0) < 1e-9);
  FUZZ_CHECK(std::isfinite(belief.entropy_bits()) && belief.entropy_bits() >= 0.0);
  const std::vector<double> hypotheses = belief.hypothesis_probabilities();
  FUZZ_CHECK(std::fabs(std::accumulate(hypotheses.begin(), hypotheses.end(), 0.0) - 1.0) < 1e-9);
}

bool valid_hypothesis(const plume::PlumeHypothesis& h, const plume::EnvConfig& c) {
  return std::isfinite(h.release_scale) && h.release_scale >= 0.0 && std::isfinite(h.wind_offset_deg) &&
         std::isfinite(h.background) && h.background >= 0.0 &&
         h.release_scale * c.a_s * (1.0 + 1.0 / c.a_r) + h.background <= plume::kMaxExpectedReading;
}

}  // namespace

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  FuzzedDataProvider in(data, size);
  const plume::EnvConfig config = plume_fuzz::fuzzed_config(in, /*wide=*/false);
  if (!plume_fuzz::is_valid(config) || !plume_fuzz::cheap_to_play(config)) return 0;
  plume::Env env(config);
  if (!plume_fuzz::reset_or_give_up(env, in.ConsumeIntegral<std::uint64_t>())) return 0;
  plume::SourceBelief belief;
  std::vector<plume::PlumeHypothesis> hypotheses;
  for (int i = in.ConsumeIntegralInRange(0, 4); i > 0; --i)
    hypotheses.push_back({plume_fuzz::any_double(in), plume_fuzz::any_double(in), plume_fuzz::any_double(in)});
  if (hypotheses.empty()) {
    belief.reset(env);
  } else {
    bool valid = true;
    for (const auto& h : hypotheses) valid = valid && valid_hypothesis(h, config);
    try {
      belief.reset(config, env.walls(), env.position(), env.wind_angle(), hypotheses);
      FUZZ_CHECK(valid);
    } catch (const std::invalid_argument&) {
      FUZZ_CHECK(!valid);
      return 0;
    }
    // Beyond the readings a sensor gives (as fuzzed_config keeps the plume), score_move sums
    // over up to a million readings per call: valid, refused nowhere, and too slow to fuzz.
    check_distribution(belief);
    for (const auto& h : hypotheses)
      if (h.release_scale * plume_fuzz::peak_reading(config) + h.background > 1000.0) return 0;
  }
  check_distribution(belief);
  while (in.remaining_bytes() > 0) {
    const plume::Cell cell{plume_fuzz::any_int(in, -2, config.height + 1), plume_fuzz::any_int(in, -2, config.width + 1)};
    const int reading = plume_fuzz::any_int(in, -3, 60);
    const bool off_grid = !plume::in_bounds(env.walls(), cell);
    try {
      belief.observe(cell, reading);
      FUZZ_CHECK(!off_grid && reading >= 0);
    } catch (const std::invalid_argument&) {
      FUZZ_CHECK(off_grid || reading < 0);
    }
    check_distribution(belief);
    if (!off_grid) {
      const plume::MoveScores scores = plume::score_move(belief, cell);
      FUZZ_CHECK(std::isfinite(scores.expected_entropy) && std::isfinite(scores.expected_space_aware));
      FUZZ_CHECK(scores.p_found >= 0.0 && scores.p_found <= 1.0 + 1e-9);
    }
  }
  return 0;
}
