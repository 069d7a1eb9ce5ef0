// SourceBelief observe with arbitrary positions and readings: an off-grid cell or a negative
// reading is refused; otherwise the belief stays a finite distribution summing to 1.
#include <numeric>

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
}

}  // namespace

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  FuzzedDataProvider in(data, size);
  const plume::EnvConfig config = plume_fuzz::fuzzed_config(in, /*wide=*/false);
  if (!plume_fuzz::is_valid(config)) return 0;
  plume::Env env(config);
  if (!plume_fuzz::reset_or_give_up(env, in.ConsumeIntegral<std::uint64_t>())) return 0;
  plume::SourceBelief belief;
  belief.reset(env);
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
