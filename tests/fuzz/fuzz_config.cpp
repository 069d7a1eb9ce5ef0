// EnvConfig from arbitrary bytes, every field over its whole type: validate() accepts it or
// throws std::invalid_argument naming the field; an accepted one runs an episode within the rules.
#include "fuzz_support.hpp"

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  FuzzedDataProvider in(data, size);
  const plume::EnvConfig config = plume_fuzz::fuzzed_config(in, /*wide=*/true, /*max_side=*/plume::kMaxGridSize);
  if (!plume_fuzz::is_valid(config) || !plume_fuzz::cheap_to_play(config)) return 0;
  plume::Env env(config);
  if (!plume_fuzz::reset_or_give_up(env, in.ConsumeIntegral<std::uint64_t>())) return 0;
  plume_fuzz::check_reset(env);
  for (int i = 0; i < 20 && !env.done(); ++i) {
    const int action = in.ConsumeIntegralInRange(0, plume::kNumActions - 1);
    const plume::Cell before = env.position();
    plume_fuzz::check_step(env, action, before, env.step(action));
  }
  return 0;
}
