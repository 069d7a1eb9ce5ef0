// Uses the installed package the way robot software would: builds a config, plays test
// episodes with space-aware infotaxis, and checks the outcome; exits non-zero on any surprise.
#include <cstdio>
#include <plume/config.hpp>
#include <plume/env.hpp>
#include <plume/policies.hpp>
#include <stdexcept>
#include <vector>

int main() {
  plume::EnvConfig config = plume::EnvConfig::preset("all_random");
  std::vector<std::uint64_t> seeds;
  for (std::uint64_t i = 0; i < 50; ++i) seeds.push_back(plume::stream_episode_seed(plume::SeedStream::kTest, 0, i));
  const auto policy = plume::make_policy("space_aware_infotaxis");
  const std::vector<plume::EpisodeOutcome> outcomes = plume::evaluate_policy(config, *policy, seeds);
  int found = 0, steps = 0;
  for (const plume::EpisodeOutcome& o : outcomes) {
    found += o.success;
    steps += o.steps;
  }
  std::printf("space_aware_infotaxis on all_random: %d / %zu found, %.1f steps on average\n", found, outcomes.size(),
              static_cast<double>(steps) / static_cast<double>(outcomes.size()));
  config.a_s = -1.0;  // refused by validation, through the installed library
  try {
    config.validate();
    return 1;
  } catch (const std::invalid_argument& e) {
    std::printf("refused as expected: %s\n", e.what());
  }
  return found == static_cast<int>(outcomes.size()) ? 0 : 1;
}
