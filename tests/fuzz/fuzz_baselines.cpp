// Each baseline's act over whole episodes of arbitrary valid configurations: always a legal
// action index, and every step keeps the rules.
#include "fuzz_support.hpp"
#include "plume/policies.hpp"

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  FuzzedDataProvider in(data, size);
  const plume::EnvConfig config = plume_fuzz::fuzzed_config(in, /*wide=*/false, /*max_side=*/8);
  if (!plume_fuzz::is_valid(config) || !plume_fuzz::cheap_to_play(config)) return 0;
  const auto& names = plume::policy_names();
  const std::string& name = names[in.ConsumeIntegralInRange<std::size_t>(0, names.size() - 1)];
  plume::PolicyOptions options;
  options.greedy_random_ties = in.ConsumeBool();
  const auto policy = plume::make_policy(name, options);
  plume::Env env(config);
  const std::uint64_t seed = in.ConsumeIntegral<std::uint64_t>();
  if (!plume_fuzz::reset_or_give_up(env, seed)) return 0;
  plume_fuzz::check_reset(env);
  policy->begin_episode(env, plume::policy_seed(seed));
  while (!env.done()) {
    const int action = policy->act(env);
    FUZZ_CHECK(action >= 0 && action < plume::kNumActions);
    const plume::Cell before = env.position();
    plume_fuzz::check_step(env, action, before, env.step(action));
  }
  return 0;
}
