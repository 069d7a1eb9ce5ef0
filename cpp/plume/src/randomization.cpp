#include "plume/randomization.hpp"

#include <algorithm>
#include <cmath>
#include <sstream>
#include <stdexcept>

#include "plume/rng.hpp"

namespace plume {
namespace {

constexpr std::uint64_t kRandomizeStream = 0x72616e646f6d697aULL;

struct RandomizableField {
  const char* name;
  double EnvConfig::*member;
};

// In the order the draws are made.
constexpr RandomizableField kFields[] = {
    {"a_w", &EnvConfig::a_w},
    {"a_d", &EnvConfig::a_d},
    {"a_s", &EnvConfig::a_s},
    {"wind_offset_deg", &EnvConfig::wind_offset_deg},
    {"wind_noise_deg", &EnvConfig::wind_noise_deg},
    {"wind_drift_deg", &EnvConfig::wind_drift_deg},
    {"sensor_background", &EnvConfig::sensor_background},
    {"sensor_gain", &EnvConfig::sensor_gain},
    {"sensor_dropout", &EnvConfig::sensor_dropout},
};

std::size_t field_index(const std::string& name) {
  for (std::size_t i = 0; i < std::size(kFields); ++i)
    if (name == kFields[i].name) return i;
  std::string known;
  for (const auto& f : kFields) known += std::string(known.empty() ? "" : ", ") + f.name;
  throw std::invalid_argument("randomize: unknown field '" + name + "', expected one of " + known);
}

std::string range_text(const FieldRange& r) {
  std::ostringstream text;
  text.precision(17);
  text << r.field << "=" << r.low << ":" << r.high;
  return text.str();
}

}  // namespace

Randomization::Randomization(std::vector<FieldRange> ranges) : ranges_(std::move(ranges)) {
  for (const FieldRange& r : ranges_) {
    field_index(r.field);
    if (!std::isfinite(r.low) || !std::isfinite(r.high))
      throw std::invalid_argument("randomize " + range_text(r) + ": LOW and HIGH must be finite");
    if (r.low > r.high) throw std::invalid_argument("randomize " + range_text(r) + ": LOW must be <= HIGH");
  }
  std::sort(ranges_.begin(), ranges_.end(),
            [](const FieldRange& a, const FieldRange& b) { return field_index(a.field) < field_index(b.field); });
  for (std::size_t i = 1; i < ranges_.size(); ++i)
    if (ranges_[i].field == ranges_[i - 1].field)
      throw std::invalid_argument("randomize: field '" + ranges_[i].field + "' is given twice");
  for (const FieldRange& r : ranges_) members_.push_back(kFields[field_index(r.field)].member);
}

void Randomization::validate(const EnvConfig& world) const {
  for (std::size_t i = 0; i < ranges_.size(); ++i) {
    const FieldRange& r = ranges_[i];
    for (const double end : {r.low, r.high}) {
      EnvConfig c = world;
      c.*members_[i] = end;
      try {
        c.validate();
      } catch (const std::invalid_argument& error) {
        throw std::invalid_argument("randomize " + range_text(r) + ": " + error.what());
      }
    }
  }
  // Two fields can bound each other (a_s, sensor_gain and sensor_background the peak reading):
  // their rules are monotone, so the world with every field at its low, and at its high, covers them.
  for (const bool high : {false, true}) {
    EnvConfig c = world;
    for (std::size_t i = 0; i < ranges_.size(); ++i) c.*members_[i] = high ? ranges_[i].high : ranges_[i].low;
    try {
      c.validate();
    } catch (const std::invalid_argument& error) {
      throw std::invalid_argument(std::string("randomize: every field at its ") + (high ? "HIGH" : "LOW") +
                                  " together: " + error.what());
    }
  }
}

EnvConfig Randomization::draw(const EnvConfig& world, std::uint64_t episode_seed) const {
  EnvConfig drawn = world;
  Rng rng(splitmix64(episode_seed ^ kRandomizeStream));
  for (std::size_t i = 0; i < ranges_.size(); ++i) {
    const FieldRange& r = ranges_[i];
    const double u = rng.uniform();
    // A range wider than the largest double (-DBL_MAX:DBL_MAX) would overflow high - low.
    const double width = r.high - r.low;
    const double value = std::isfinite(width) ? r.low + width * u : r.low * (1.0 - u) + r.high * u;
    drawn.*members_[i] = std::min(std::max(value, r.low), r.high);  // rounding only
  }
  return drawn;
}

const std::vector<std::string>& Randomization::field_names() {
  static const std::vector<std::string> names = [] {
    std::vector<std::string> out;
    for (const auto& f : kFields) out.emplace_back(f.name);
    return out;
  }();
  return names;
}

}  // namespace plume
