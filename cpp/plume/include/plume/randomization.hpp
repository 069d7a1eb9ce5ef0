// Domain randomization: world fields drawn anew for every episode, so a learner trains on worlds
// that differ from the model the way a real plume does (its release rate, the wind sensor's
// offset, the gas sensor's background ...).
#pragma once

#include <cstdint>
#include <string>
#include <vector>

#include "plume/config.hpp"
#include "plume/export.hpp"

namespace plume {

// One world field drawn uniformly in [low, high] per episode; the value replaces the field.
struct FieldRange {
  std::string field;
  double low = 0.0;
  double high = 0.0;
};

class PLUME_API Randomization {
 public:
  Randomization() = default;
  // Throws std::invalid_argument for a field that cannot be randomized, a field given twice, a
  // non-finite end or low > high. The ranges are kept in field_names() order, so the draws do
  // not depend on the order they were given in.
  explicit Randomization(std::vector<FieldRange> ranges);

  // Throws std::invalid_argument, naming the field and its range, when either end is not a valid
  // value of that field in `world` (every field's valid values form an interval, so then every
  // value between them is valid too).
  void validate(const EnvConfig& world) const;
  // The world of the episode with this seed: `world` with every field drawn from its range, from
  // a stream of the seed that nothing else draws from.
  EnvConfig draw(const EnvConfig& world, std::uint64_t episode_seed) const;

  bool empty() const { return ranges_.empty(); }
  const std::vector<FieldRange>& ranges() const { return ranges_; }
  // The fields that can be randomized: the plume's and the perturbations of EnvConfig.
  static const std::vector<std::string>& field_names();

 private:
  std::vector<FieldRange> ranges_;
  std::vector<double EnvConfig::*> members_;  // the field each range sets, looked up once
};

}  // namespace plume
