// One struct holds every number of the simulated world: shapes, plume parameters, rewards.
#pragma once

#include <Eigen/Core>
#include <array>
#include <cstdint>
#include <memory>
#include <string>
#include <vector>

#include "plume/export.hpp"

namespace plume {

// Row-major H x W map; 1 marks a wall cell.
using WallMap = Eigen::Array<std::uint8_t, Eigen::Dynamic, Eigen::Dynamic, Eigen::RowMajor>;
// Row-major H x W field of doubles (expected readings, for plots and model-based searchers).
using Field = Eigen::Array<double, Eigen::Dynamic, Eigen::Dynamic, Eigen::RowMajor>;

enum class WallMode { kRandom, kNone, kFixed };
enum class StartMode { kRandom, kFixed };
enum class SourceMode { kRandom, kFixed };
// Channel 0: the paper's (1 current cell, 0.5 visited), or visit counts (-n at the current cell
// on its n-th visit, +n at other cells visited n times), which tells a policy it is looping.
enum class TrajectoryEncoding { kPaper, kVisits };
// What the robot is shown: the paper's four channels; or those and a fifth, the Bayesian posterior
// over source cells from its own readings (plume/belief.hpp), which the belief learner reads; or
// those five and a sixth, the posterior's expected walking distance to the source from each cell.
enum class Observation { kPaper, kBelief, kBeliefDistance };
// Where the readings come from: the paper's time-averaged plume (Eq. 4-7); a puff plume simulated
// per episode (plume/puff_plume.hpp); or a recorded concentration movie.
enum class PlumeKind { kModel, kPuff, kMovie };

constexpr int kMinGridSize = 3;
// The largest expected reading a config may give, a_s (1 + 1 / a_r) at the source: far above any
// gas sensor's count, and low enough that a Poisson draw always fits an int and a float exactly.
constexpr double kMaxExpectedReading = 1e6;
constexpr int kMaxGridSize = 128;
// Cell sizes a world may have, in metres: a millimetre to a kilometre. Beyond them the plume's
// distances squared would overflow or vanish, and no gas search measures its cells so.
constexpr double kMinCellM = 1e-3;
constexpr double kMaxCellM = 1e3;
// The largest grid the expected_distance channel is computed for: its moves between every pair of
// cells take cells^2 doubles (8 MiB here) per environment.
constexpr int kMaxDistanceCells = 1024;
constexpr int kNumActions = 4;              // 0 up (row-1), 1 down (row+1), 2 left (col-1), 3 right (col+1)
constexpr int kPaperChannels = 4;           // trajectory, reading, wind (turns), walls
constexpr int kBeliefChannels = 5;          // ... and the posterior P(source at cell)
constexpr int kBeliefDistanceChannels = 6;  // ... and E[moves from the cell to the source]
// The names of the contract, in index order; the binding exports them to Python.
constexpr std::array<const char*, kNumActions> kActionNames = {"up", "down", "left", "right"};
constexpr std::array<const char*, kBeliefDistanceChannels> kChannelNames = {"trajectory", "reading", "wind_turns",
                                                                            "walls",      "belief",  "expected_distance"};
// Channel 0 codes of the paper's trajectory encoding.
constexpr float kCurrentCell = 1.0f;
constexpr float kVisitedCell = 0.5f;

// A recorded plume, already on a world's grid at one frame per step: the concentration in each
// frame, and the direction the wind blows (radians, plume_model.hpp's convention), either one per
// frame or one per frame and cell.
class PLUME_API Movie {
 public:
  // concentration: frames x height x width, row-major; wind_angle: frames, or frames x height x
  // width. Throws std::invalid_argument naming what is wrong: the shapes, a concentration that is
  // NaN, infinite or negative, a wind angle that is not finite.
  Movie(int frames, int height, int width, std::vector<double> concentration, std::vector<double> wind_angle);

  int frames() const { return frames_; }
  int height() const { return height_; }
  int width() const { return width_; }
  double peak() const { return peak_; }  // the largest concentration in any frame
  bool wind_per_cell() const { return wind_angle_.size() != static_cast<std::size_t>(frames_); }
  const std::vector<double>& concentration() const { return concentration_; }
  const std::vector<double>& wind_angle() const { return wind_angle_; }
  double at(int frame, int row, int col) const { return concentration_[index(frame, row, col)]; }
  double wind_at(int frame, int row, int col) const {
    return wind_per_cell() ? wind_angle_[index(frame, row, col)] : wind_angle_[static_cast<std::size_t>(frame)];
  }

 private:
  std::size_t index(int frame, int row, int col) const {
    return (static_cast<std::size_t>(frame) * static_cast<std::size_t>(height_) + static_cast<std::size_t>(row)) *
               static_cast<std::size_t>(width_) +
           static_cast<std::size_t>(col);
  }
  int frames_, height_, width_;
  std::vector<double> concentration_, wind_angle_;
  double peak_ = 0.0;
};

struct PLUME_API EnvConfig {
  int height = 10;
  int width = 10;
  int episode_length = 100;
  // What a cell measures. The plume's lengths are in metres, so one site at 0.5 m and at 1 m
  // cells has the same plume; at 1 m (the paper's grid) metres and cells are the same numbers.
  double cell_m = 1.0;

  // Plume model, the paper's Eq. 4-7 (calibrated defaults: docs/calibration.md), with x and y
  // the downwind and crosswind distances in metres.
  double a_w = 1.0;   // plume width at the source (m)
  double a_d = 0.4;   // plume widening per metre downwind
  double a_c = 0.01;  // decay along the wind: r_x = 1 - a_c x^2 (the plume ends a_c^(-1/2) m downwind)
  double a_r = 1.5;   // random-walk (molecular) term: r_m = 1 / (a_r (x^2 + y^2 + 1))
  double a_s = 1.0;   // release rate

  // Where the readings come from. The model-based searchers and the belief channel always reason
  // with Eq. 4-7 and the fields above, whatever the world's plume is.
  PlumeKind plume = PlumeKind::kModel;
  double step_s = 1.0;  // seconds per step: how far the puff plume advances, or one movie frame
  // The puff plume (plume = kPuff), in metres and seconds; the defaults' choice: docs/worlds.md.
  int puff_substeps = 10;               // integration steps per step
  double wind_speed_mps = 1.0;          // the mean wind (its direction is the episode's wind angle)
  double wind_node_m = 2.0;             // spacing of the wind field's nodes
  double wind_diffusivity = 1.0;        // K of the wind field (m^2/s)
  double wind_meander_gain = 0.4;       // the corners' coloured noise (Farrell et al.'s gain,
  double wind_meander_damping = 0.1;    // damping ratio
  double wind_meander_bandwidth = 0.2;  // and natural frequency, 1/s)
  double puff_release_rate = 10.0;      // puffs per second, a Poisson process
  double puff_amount = 0.27;            // what one puff carries: a concentration times m^3
  double puff_radius_m = 0.3;           // a new puff's radius
  double puff_spread_rate = 0.01;       // growth of a puff's squared radius (m^2/s)
  double puff_diffusion = 0.7;          // centre-line relative diffusion (m/s^0.5)
  // The recorded plume (plume = kMovie), shared by every copy of the config; its source is the
  // fixed source (source_mode = kFixed).
  std::shared_ptr<const Movie> movie;

  WallMode wall_mode = WallMode::kRandom;
  int wall_segments_min = 1;
  int wall_segments_max = 3;
  int wall_length_min = 2;
  int wall_length_max = 5;
  // Random walls never cut a free cell off: the free cells outside the largest free region
  // become walls, so every free cell is reachable from every other (off in the paper's presets,
  // whose layouts sometimes enclose a pocket of floor that no start or source uses).
  bool free_connected = false;
  WallMap fixed_walls;  // used when wall_mode == kFixed; must be height x width

  StartMode start_mode = StartMode::kRandom;
  int start_row = 3;
  int start_col = 3;

  // A known leak (a site's valve, a world file's G): the source sits at this cell every episode.
  SourceMode source_mode = SourceMode::kRandom;
  int source_row = 0;
  int source_col = 0;

  TrajectoryEncoding trajectory = TrajectoryEncoding::kPaper;
  Observation observation = Observation::kPaper;

  int min_start_distance = 2;  // Manhattan distance from start to source, at least
  int success_distance = 1;    // success when the robot is this close (Manhattan) to the source

  double reward_success = 20.0;
  double reward_failure = -10.0;
  double reward_step = -0.5;

  // Where the world is not the model: what the robot measures differs from the plume model the
  // searchers reason with. All off by default, and then episodes are exactly the unperturbed ones.
  double wind_offset_deg = 0.0;    // the measured wind direction is off by this much ...
  double wind_noise_deg = 0.0;     // ... plus Gaussian noise of this standard deviation, drawn at every reading
  double wind_drift_deg = 0.0;     // the true wind turns by a Gaussian random walk of this step, every step
  double sensor_background = 0.0;  // Poisson counts added to every reading (mean per reading)
  double sensor_gain = 1.0;        // the sensor's counts have mean gain x lambda
  double sensor_dropout = 0.0;     // probability that a reading comes back 0
  bool perturbed() const {
    return wind_offset_deg != 0.0 || wind_noise_deg != 0.0 || wind_drift_deg != 0.0 || sensor_background != 0.0 ||
           sensor_gain != 1.0 || sensor_dropout != 0.0;
  }

  // Throws std::invalid_argument naming the first invalid field and its value.
  void validate() const;

  // A preset by name, one of preset_names(); throws std::invalid_argument otherwise.
  static EnvConfig preset(const std::string& name);
  // The paper's three (10 x 10, 1 m cells), then the worlds at a site's size.
  static const std::vector<std::string>& preset_names();
  static const std::vector<std::string>& paper_preset_names();
  // This world (a room of height x width cells of cell_m) as a site of the given size and cell:
  // the same plume in metres; random walls as often (segments per square metre) and as long (in
  // metres) as here, never cutting a free cell off; the start and success distances the same in
  // metres; an episode length in proportion to height + width; and at finer cells, as many more
  // puff sub-steps as keep a puff's move per sub-step within a cell. Fixed walls, start or source
  // are refused (they belong to one grid).
  EnvConfig at_size(int new_height, int new_width, double new_cell_m) const;

  int cells() const { return height * width; }
  int channels() const {
    switch (observation) {
      case Observation::kBelief:
        return kBeliefChannels;
      case Observation::kBeliefDistance:
        return kBeliefDistanceChannels;
      default:
        return kPaperChannels;
    }
  }
  bool observes_belief() const { return observation != Observation::kPaper; }
  int obs_size() const { return channels() * height * width; }
};

}  // namespace plume
