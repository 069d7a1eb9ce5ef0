// Thin pybind11 layer over cpp/plume: numpy views of the C++ buffers, the GIL released while stepping.
#include <pybind11/eigen.h>
#include <pybind11/numpy.h>
#include <pybind11/pybind11.h>
#include <pybind11/stl.h>

#include <algorithm>
#include <cmath>
#include <map>
#include <optional>
#include <sstream>
#include <stdexcept>
#include <string>
#include <tuple>

#include "plume/config.hpp"
#include "plume/env.hpp"
#include "plume/grid.hpp"
#include "plume/plume_model.hpp"
#include "plume/policies.hpp"
#include "plume/randomization.hpp"
#include "plume/vec_env.hpp"
#include "plume/version.hpp"

namespace py = pybind11;
using namespace plume;

namespace {

const std::map<std::string, WallMode> kWallModes = {
    {"random", WallMode::kRandom}, {"none", WallMode::kNone}, {"fixed", WallMode::kFixed}};
const std::map<std::string, TrajectoryEncoding> kTrajectories = {{"paper", TrajectoryEncoding::kPaper},
                                                                 {"visits", TrajectoryEncoding::kVisits}};
const std::map<std::string, Observation> kObservations = {
    {"paper", Observation::kPaper}, {"belief", Observation::kBelief}, {"belief_distance", Observation::kBeliefDistance}};
const std::map<std::string, PlumeKind> kPlumes = {
    {"model", PlumeKind::kModel}, {"puff", PlumeKind::kPuff}, {"movie", PlumeKind::kMovie}};
const std::map<std::string, StartMode> kStartModes = {{"random", StartMode::kRandom}, {"fixed", StartMode::kFixed}};
const std::map<std::string, SourceMode> kSourceModes = {{"random", SourceMode::kRandom}, {"fixed", SourceMode::kFixed}};
const std::map<std::string, SeedStream> kStreams = {
    {"train", SeedStream::kTrain}, {"validation", SeedStream::kValidation}, {"test", SeedStream::kTest}};

template <typename Enum>
Enum parse(const std::map<std::string, Enum>& names, const char* what, const std::string& name) {
  const auto it = names.find(name);
  if (it != names.end()) return it->second;
  std::string expected;
  for (const auto& [key, value] : names) expected += (expected.empty() ? "" : ", ") + key;
  throw std::invalid_argument(std::string(what) + " must be one of " + expected + ", got '" + name + "'");
}

template <typename Enum>
std::string name_of(const std::map<std::string, Enum>& names, Enum value) {
  for (const auto& [key, v] : names)
    if (v == value) return key;
  return "?";
}

WallMap to_wall_map(const py::handle& value, const std::string& what = "EnvConfig.fixed_walls") {
  const py::array array = py::array::ensure(value);
  if (!array || array.ndim() != 2)
    throw std::invalid_argument(what + " must be a 2-D array of 0/1 or bool, got " +
                                std::string(py::str(py::type::handle_of(value))) +
                                (array ? " with " + std::to_string(array.ndim()) + " dimensions" : ""));
  const char kind = array.dtype().kind();
  if (kind != 'b' && kind != 'i' && kind != 'u' && kind != 'f')
    throw std::invalid_argument(what + " must hold 0/1 as bool, integers or floats, got dtype " +
                                std::string(py::str(array.dtype())));
  // Every value as a double: exact for 0 and 1, and a float map's 0.5 or NaN is seen as it is.
  const auto cells = py::array_t<double, py::array::c_style | py::array::forcecast>::ensure(array);
  WallMap walls(array.shape(0), array.shape(1));
  const double* data = cells.data();
  for (py::ssize_t i = 0; i < cells.size(); ++i) {
    if (data[i] != 0.0 && data[i] != 1.0) {
      std::ostringstream value;
      value << data[i];
      throw std::invalid_argument(what + " must hold only 0 and 1, got " + value.str() + " at (" +
                                  std::to_string(i / array.shape(1)) + ", " + std::to_string(i % array.shape(1)) + ")");
    }
    walls.data()[i] = static_cast<std::uint8_t>(data[i]);
  }
  return walls;
}

py::array_t<bool> wall_array(const WallMap& walls) {
  py::array_t<bool> out({walls.rows(), walls.cols()});
  auto view = out.mutable_unchecked<2>();
  for (Eigen::Index r = 0; r < walls.rows(); ++r)
    for (Eigen::Index c = 0; c < walls.cols(); ++c) view(r, c) = walls(r, c) != 0;
  return out;
}

// Every EnvConfig field once, in to_dict order: its name, how Python reads it, how Python sets it.
struct FieldBinding {
  const char* name;
  py::object (*get)(const EnvConfig&);
  void (*set)(EnvConfig&, const py::handle&);
};
#define PLUME_FIELD(name, type)                                                                                                 \
  FieldBinding {                                                                                                                \
#name, [](const EnvConfig& c) -> py::object { return py::cast(c.name); },                                                   \
                                                                           [](EnvConfig & c,                                    \
                                                                              const py::handle& v) { c.name = v.cast<type>(); } \
  }
#define PLUME_ENUM_FIELD(name, names)                                                                 \
  FieldBinding {                                                                                      \
#name, [](const EnvConfig& c) -> py::object { return py::cast(name_of(names, c.name)); },           \
        [](EnvConfig& c, const py::handle& v) { c.name = parse(names, "EnvConfig." #name, v.cast<std::string>()); } \
  }
const std::vector<FieldBinding> kFields = {
    PLUME_FIELD(height, int),
    PLUME_FIELD(width, int),
    PLUME_FIELD(episode_length, int),
    PLUME_FIELD(cell_m, double),
    PLUME_FIELD(a_w, double),
    PLUME_FIELD(a_d, double),
    PLUME_FIELD(a_c, double),
    PLUME_FIELD(a_r, double),
    PLUME_FIELD(a_s, double),
    PLUME_ENUM_FIELD(plume, kPlumes),
    PLUME_FIELD(step_s, double),
    PLUME_FIELD(puff_substeps, int),
    PLUME_FIELD(wind_speed_mps, double),
    PLUME_FIELD(wind_node_m, double),
    PLUME_FIELD(wind_diffusivity, double),
    PLUME_FIELD(wind_meander_gain, double),
    PLUME_FIELD(wind_meander_damping, double),
    PLUME_FIELD(wind_meander_bandwidth, double),
    PLUME_FIELD(puff_release_rate, double),
    PLUME_FIELD(puff_amount, double),
    PLUME_FIELD(puff_radius_m, double),
    PLUME_FIELD(puff_spread_rate, double),
    PLUME_FIELD(puff_diffusion, double),
    PLUME_ENUM_FIELD(wall_mode, kWallModes),
    PLUME_FIELD(wall_segments_min, int),
    PLUME_FIELD(wall_segments_max, int),
    PLUME_FIELD(wall_length_min, int),
    PLUME_FIELD(wall_length_max, int),
    PLUME_FIELD(free_connected, bool),
    {"fixed_walls",  // a list of 0/1 rows while the walls are fixed, else None
     [](const EnvConfig& c) -> py::object {
       return c.wall_mode == WallMode::kFixed ? py::object(wall_array(c.fixed_walls).attr("tolist")()) : py::none();
     },
     [](EnvConfig& c, const py::handle& v) { c.fixed_walls = to_wall_map(v); }},
    PLUME_ENUM_FIELD(start_mode, kStartModes),
    PLUME_FIELD(start_row, int),
    PLUME_FIELD(start_col, int),
    PLUME_ENUM_FIELD(source_mode, kSourceModes),
    PLUME_FIELD(source_row, int),
    PLUME_FIELD(source_col, int),
    PLUME_ENUM_FIELD(trajectory, kTrajectories),
    PLUME_ENUM_FIELD(observation, kObservations),
    PLUME_FIELD(min_start_distance, int),
    PLUME_FIELD(success_distance, int),
    PLUME_FIELD(reward_success, double),
    PLUME_FIELD(reward_failure, double),
    PLUME_FIELD(reward_step, double),
    PLUME_FIELD(wind_offset_deg, double),
    PLUME_FIELD(wind_noise_deg, double),
    PLUME_FIELD(wind_drift_deg, double),
    PLUME_FIELD(sensor_background, double),
    PLUME_FIELD(sensor_gain, double),
    PLUME_FIELD(sensor_dropout, double),
};
#undef PLUME_FIELD
#undef PLUME_ENUM_FIELD

const FieldBinding& field_named(const std::string& name) {
  for (const FieldBinding& field : kFields)
    if (name == field.name) return field;
  // Python's repr of the name: a NUL or a control character would cut or garble the message.
  throw std::invalid_argument("EnvConfig has no field " + std::string(py::repr(py::str(name))));
}

void set_field(EnvConfig& config, const std::string& name, const py::handle& value) {
  const FieldBinding& field = field_named(name);
  try {
    field.set(config, value);
  } catch (const py::cast_error&) {
    throw std::invalid_argument("EnvConfig." + name + " got " + std::string(py::repr(value)) + " of type " +
                                std::string(py::str(py::type::handle_of(value))));
  }
}

py::dict to_dict(const EnvConfig& c) {
  py::dict d;
  for (const FieldBinding& field : kFields) d[field.name] = field.get(c);
  return d;
}

EnvConfig from_kwargs(const py::dict& kwargs, std::shared_ptr<const Movie> movie = nullptr) {
  EnvConfig config;
  for (const auto& [key, value] : kwargs) {
    if (value.is_none() && key.cast<std::string>() == "fixed_walls") continue;
    set_field(config, key.cast<std::string>(), value);
  }
  config.movie = std::move(movie);
  config.validate();
  return config;
}

// A read-only numpy view of C++ memory owned by `owner`: no copy, valid while owner lives.
template <typename T>
py::array view(T* data, std::vector<py::ssize_t> shape, const py::object& owner) {
  py::array out(py::dtype::of<T>(), shape, data, owner);
  py::detail::array_proxy(out.ptr())->flags &= ~py::detail::npy_api::NPY_ARRAY_WRITEABLE_;
  return out;
}

py::array bool_view(std::uint8_t* data, py::ssize_t n, const py::object& owner) {
  py::array out(py::dtype("bool"), {n}, data, owner);
  py::detail::array_proxy(out.ptr())->flags &= ~py::detail::npy_api::NPY_ARRAY_WRITEABLE_;
  return out;
}

// Checks a caller's observation buffer: float32, C-contiguous, writable, (N, C, H, W).
float* obs_buffer(const py::object& buffer, const EnvConfig& config, int num_envs) {
  if (!py::isinstance<py::array>(buffer))
    throw std::invalid_argument("obs_buffer must be a numpy array, got " + std::string(py::str(py::type::handle_of(buffer))));
  py::array array = buffer.cast<py::array>();
  // Dtype equivalence, not identity: an equal native float32 descriptor may be another object.
  if (!py::isinstance<py::array_t<float>>(array))
    throw std::invalid_argument("obs_buffer must have dtype float32, got " + std::string(py::str(array.dtype())));
  const std::vector<py::ssize_t> expected = {num_envs, config.channels(), config.height, config.width};
  std::vector<py::ssize_t> shape(array.shape(), array.shape() + array.ndim());
  if (shape != expected) {
    std::string got = "(";
    for (std::size_t i = 0; i < shape.size(); ++i) got += (i ? ", " : "") + std::to_string(shape[i]);
    throw std::invalid_argument("obs_buffer must have shape (" + std::to_string(num_envs) + ", " +
                                std::to_string(config.channels()) + ", " + std::to_string(config.height) + ", " +
                                std::to_string(config.width) + "), got " + got + (shape.size() == 1 ? ",)" : ")"));
  }
  if (!(array.flags() & py::array::c_style)) throw std::invalid_argument("obs_buffer must be C-contiguous");
  if (!array.writeable()) throw std::invalid_argument("obs_buffer must be writable");
  return static_cast<float*>(array.mutable_data());
}

template <typename Action>
void step_with(VecEnv& env, const py::array& actions) {
  const Action* data = static_cast<const Action*>(actions.data());
  py::gil_scoped_release release;
  env.step(data);
}

void step_vec(VecEnv& env, const py::object& actions_in) {
  const py::array actions = py::array::ensure(actions_in);
  if (!actions) throw std::invalid_argument("actions must be an integer array");
  if (actions.ndim() != 1 || actions.shape(0) != env.num_envs())
    throw std::invalid_argument("actions must have shape (" + std::to_string(env.num_envs()) + ",), got " +
                                std::string(py::str(py::tuple(actions.attr("shape")))));
  if (!(actions.flags() & py::array::c_style)) throw std::invalid_argument("actions must be C-contiguous");
  if (py::isinstance<py::array_t<std::int64_t>>(actions)) return step_with<std::int64_t>(env, actions);
  if (py::isinstance<py::array_t<std::int32_t>>(actions)) return step_with<std::int32_t>(env, actions);
  throw std::invalid_argument("actions must have dtype int64 or int32, got " + std::string(py::str(actions.dtype())));
}

int checked_action(const py::handle& action) {
  if (py::isinstance<py::bool_>(action) || !(py::isinstance<py::int_>(action) || py::hasattr(action, "__index__")))
    throw std::invalid_argument("action must be an integer in 0..3, got " + std::string(py::repr(action)));
  const long long value = py::reinterpret_steal<py::int_>(PyNumber_Index(action.ptr())).cast<long long>();
  if (value < 0 || value >= kNumActions) throw std::invalid_argument("action must be in 0..3, got " + std::to_string(value));
  return static_cast<int>(value);
}

Cell checked_cell(const WallMap& walls, const char* name, int row, int col) {
  if (!in_bounds(walls, {row, col}))
    throw std::invalid_argument(std::string(name) + " (" + std::to_string(row) + ", " + std::to_string(col) + ") is off the " +
                                std::to_string(walls.rows()) + " x " + std::to_string(walls.cols()) + " grid");
  return {row, col};
}

py::tuple cell_tuple(Cell c) { return py::make_tuple(c.row, c.col); }

using DoubleArray = py::array_t<double, py::array::c_style | py::array::forcecast>;

std::shared_ptr<const Movie> movie_of(const DoubleArray& concentration, const DoubleArray& wind_angle) {
  if (concentration.ndim() != 3)
    throw std::invalid_argument("movie: the concentration must be an array of (time, y, x), got " +
                                std::to_string(concentration.ndim()) + " dimensions");
  if (wind_angle.ndim() != 1 && wind_angle.ndim() != 3)
    throw std::invalid_argument("movie: the wind angle must be an array of (time,) or (time, y, x), got " +
                                std::to_string(wind_angle.ndim()) + " dimensions");
  const auto frames = concentration.shape(0), height = concentration.shape(1), width = concentration.shape(2);
  if (wind_angle.shape(0) != frames ||
      (wind_angle.ndim() == 3 && (wind_angle.shape(1) != height || wind_angle.shape(2) != width)))
    throw std::invalid_argument("movie: the wind angle's shape must be the concentration's (time, y, x) or (time,)");
  std::vector<double> values(concentration.data(), concentration.data() + concentration.size());
  std::vector<double> angles(wind_angle.data(), wind_angle.data() + wind_angle.size());
  return std::make_shared<const Movie>(static_cast<int>(frames), static_cast<int>(height), static_cast<int>(width),
                                       std::move(values), std::move(angles));
}

// A puff plume with the walls it sees (PuffPlume keeps a pointer to them).
struct PuffPlumeWithWalls {
  PuffPlume plume;
  WallMap walls;
  Cell checked(int row, int col) const {
    if (row < 0 || col < 0 || row >= walls.rows() || col >= walls.cols())
      throw std::invalid_argument("cell (" + std::to_string(row) + ", " + std::to_string(col) + ") is off the " +
                                  std::to_string(walls.rows()) + " x " + std::to_string(walls.cols()) + " grid");
    return {row, col};
  }
};

py::array_t<double> movie_array(const std::vector<double>& values, std::vector<py::ssize_t> shape) {
  py::array_t<double> out(shape);
  std::copy(values.begin(), values.end(), out.mutable_data());
  return out;
}

// Seeds and indices arrive as Python ints: refuse negatives, floats and bools by name.
std::uint64_t to_u64(const py::handle& value, const char* name) {
  if (py::isinstance<py::bool_>(value) || !py::hasattr(value, "__index__"))
    throw std::invalid_argument(std::string(name) + " must be an integer in [0, 2**64), got " + std::string(py::repr(value)));
  const py::int_ number = py::reinterpret_steal<py::int_>(PyNumber_Index(value.ptr()));
  if (number < py::int_(0) || number >= py::int_(1).attr("__lshift__")(64))
    throw std::invalid_argument(std::string(name) + " must be an integer in [0, 2**64), got " + std::string(py::repr(value)));
  return number.cast<std::uint64_t>();
}

std::vector<std::uint64_t> seed_vector(const py::object& seeds_in) {
  const py::array seeds = py::array::ensure(seeds_in);
  if (!seeds || seeds.ndim() != 1) throw std::invalid_argument("episode_seeds must be a 1-D array of uint64");
  if (!py::isinstance<py::array_t<std::uint64_t>>(seeds))
    throw std::invalid_argument("episode_seeds must have dtype uint64, got " + std::string(py::str(seeds.dtype())));
  const auto contiguous = py::array_t<std::uint64_t, py::array::c_style>::ensure(seeds);
  return {contiguous.data(), contiguous.data() + contiguous.size()};
}

// randomize={field: (low, high), ...}, or None for none.
Randomization randomization_of(const py::object& ranges_in) {
  if (ranges_in.is_none()) return {};
  if (!py::isinstance<py::dict>(ranges_in))
    throw std::invalid_argument("randomize must be a dict {field: (low, high)}, got " + std::string(py::repr(ranges_in)));
  std::vector<FieldRange> ranges;
  for (const auto& [key, value] : ranges_in.cast<py::dict>()) {
    const std::string field = py::str(key);
    const bool is_pair = py::isinstance<py::sequence>(value) && !py::isinstance<py::str>(value) && py::len(value) == 2;
    if (!is_pair)
      throw std::invalid_argument("randomize[" + field + "] must be a (low, high) pair, got " + std::string(py::repr(value)));
    const py::sequence pair = value.cast<py::sequence>();
    for (const py::handle end : pair)
      if (py::isinstance<py::bool_>(end) || !(py::isinstance<py::int_>(end) || py::isinstance<py::float_>(end)))
        throw std::invalid_argument("randomize[" + field + "] must be a pair of numbers, got " + std::string(py::repr(value)));
    ranges.push_back({field, pair[0].cast<double>(), pair[1].cast<double>()});
  }
  return Randomization(std::move(ranges));
}

// hypotheses=[(release_scale, wind_offset_deg, background), ...], or None for the model as it is.
std::vector<PlumeHypothesis> hypotheses_of(const std::optional<std::vector<std::tuple<double, double, double>>>& given) {
  if (!given) return {PlumeHypothesis{}};
  std::vector<PlumeHypothesis> out;
  for (const auto& [scale, offset, background] : *given) out.push_back({scale, offset, background});
  if (out.empty()) throw std::invalid_argument("hypotheses: give at least one (release_scale, wind_offset_deg, background)");
  return out;
}

py::dict ranges_dict(const Randomization& randomization) {
  py::dict out;
  for (const FieldRange& r : randomization.ranges()) out[py::str(r.field)] = py::make_tuple(r.low, r.high);
  return out;
}

py::array_t<double> field_array(const std::vector<double>& values, int width) {
  if (width == 0) throw std::logic_error("SourceBelief: call reset(env) first");
  const py::ssize_t height = static_cast<py::ssize_t>(values.size()) / width;
  py::array_t<double> out({height, static_cast<py::ssize_t>(width)});
  std::copy(values.begin(), values.end(), out.mutable_data());
  return out;
}

}  // namespace

PYBIND11_MODULE(_core, m) {
  m.doc() = "plumeseek's C++ gas-plume simulator";
  m.attr("__version__") = plume::version();
  m.attr("BUILD_INFO") = plume::build_info();
  m.attr("NUM_ACTIONS") = kNumActions;
  m.attr("MIN_GRID_SIZE") = kMinGridSize;
  m.attr("MAX_GRID_SIZE") = kMaxGridSize;
  m.attr("MAX_STREAM_SEED") = kMaxStreamSeed;
  m.attr("ACTIONS") = py::tuple(py::cast(std::vector<std::string>(kActionNames.begin(), kActionNames.end())));
  m.attr("CHANNELS") = py::tuple(py::cast(std::vector<std::string>(kChannelNames.begin(), kChannelNames.end())));
  m.attr("TRAJECTORY_CURRENT") = kCurrentCell;
  m.attr("TRAJECTORY_VISITED") = kVisitedCell;
  py::list encodings;
  for (const auto& [name, value] : kTrajectories) encodings.append(name);
  m.attr("TRAJECTORY_ENCODINGS") = py::tuple(encodings);
  py::list observations;
  for (const auto& [name, value] : kObservations) observations.append(name);
  m.attr("OBSERVATIONS") = py::tuple(observations);
  m.attr("PRESETS") = py::tuple(py::cast(EnvConfig::paper_preset_names()));
  std::vector<std::string> site_presets;
  for (const std::string& name : EnvConfig::preset_names())
    if (std::find(EnvConfig::paper_preset_names().begin(), EnvConfig::paper_preset_names().end(), name) ==
        EnvConfig::paper_preset_names().end())
      site_presets.push_back(name);
  m.attr("SITE_PRESETS") = py::tuple(py::cast(site_presets));
  m.attr("MIN_CELL_M") = kMinCellM;
  m.attr("MAX_CELL_M") = kMaxCellM;
  m.attr("RANDOMIZABLE_FIELDS") = py::tuple(py::cast(Randomization::field_names()));

  py::class_<Movie, std::shared_ptr<Movie>>(m, "Movie",
                                            "A recorded plume on a world's grid, one frame per step (plumeseek.movies).")
      .def(py::init([](const DoubleArray& concentration, const DoubleArray& wind_angle) {
             return std::const_pointer_cast<Movie>(movie_of(concentration, wind_angle));
           }),
           py::arg("concentration"), py::arg("wind_angle"),
           "concentration: (time, y, x), finite and >= 0; wind_angle: radians, (time,) or (time, y, x).")
      .def_property_readonly("frames", &Movie::frames)
      .def_property_readonly("height", &Movie::height)
      .def_property_readonly("width", &Movie::width)
      .def_property_readonly("peak", &Movie::peak)
      .def_property_readonly("concentration",
                             [](const Movie& movie) {
                               return movie_array(movie.concentration(), {movie.frames(), movie.height(), movie.width()});
                             })
      .def_property_readonly("wind_angle",
                             [](const Movie& movie) {
                               if (movie.wind_per_cell())
                                 return movie_array(movie.wind_angle(), {movie.frames(), movie.height(), movie.width()});
                               return movie_array(movie.wind_angle(), {movie.frames()});
                             })
      .def(py::pickle(
          [](const Movie& movie) {
            return py::make_tuple(movie_array(movie.concentration(), {movie.frames(), movie.height(), movie.width()}),
                                  movie.wind_per_cell()
                                      ? movie_array(movie.wind_angle(), {movie.frames(), movie.height(), movie.width()})
                                      : movie_array(movie.wind_angle(), {movie.frames()}));
          },
          [](const py::tuple& state) {
            return std::const_pointer_cast<Movie>(movie_of(state[0].cast<DoubleArray>(), state[1].cast<DoubleArray>()));
          }));

  py::class_<PuffPlumeWithWalls>(m, "PuffPlume",
                                 "The puff plume of plume = 'puff' alone, without a robot (plume/puff_plume.hpp).")
      .def(py::init([](const EnvConfig& config) {
             config.validate();
             if (config.plume != PlumeKind::kPuff)
               throw std::invalid_argument("PuffPlume: the config's plume must be 'puff', got '" +
                                           name_of(kPlumes, config.plume) + "'");
             return PuffPlumeWithWalls{PuffPlume(config), WallMap::Zero(config.height, config.width)};
           }),
           py::arg("config"))
      .def(
          "reset",
          [](PuffPlumeWithWalls& p, const py::handle& walls, std::pair<int, int> source, double wind_angle,
             const py::handle& seed) {
            WallMap map = to_wall_map(walls, "walls");
            if (map.rows() != p.walls.rows() || map.cols() != p.walls.cols())
              throw std::invalid_argument("walls must be the config's " + std::to_string(p.walls.rows()) + " x " +
                                          std::to_string(p.walls.cols()) + " grid");
            p.walls = map;
            const Cell s = p.checked(source.first, source.second);
            if (p.walls(s.row, s.col) != 0) throw std::invalid_argument("the source must be a free cell");
            if (!std::isfinite(wind_angle)) throw std::invalid_argument("wind_angle must be finite");
            p.plume.reset(&p.walls, (p.walls != 0).any(), s, wind_angle, to_u64(seed, "seed"));
          },
          py::arg("walls"), py::arg("source"), py::arg("wind_angle"), py::arg("seed"),
          "A new plume from the seed: the wind at its mean, then grown for warmup_s before time 0.")
      .def(
          "advance_step", [](PuffPlumeWithWalls& p) { p.plume.advance_step(); }, "step_s seconds in puff_substeps sub-steps.")
      .def(
          "concentration",
          [](const PuffPlumeWithWalls& p, int row, int col) { return p.plume.concentration(p.checked(row, col)); },
          py::arg("row"), py::arg("col"))
      .def(
          "wind_angle_at",
          [](const PuffPlumeWithWalls& p, int row, int col) { return p.plume.wind_angle_at(p.checked(row, col)); },
          py::arg("row"), py::arg("col"))
      .def("concentration_field", [](const PuffPlumeWithWalls& p) { return p.plume.concentration_field(); })
      .def_property_readonly("puffs", [](const PuffPlumeWithWalls& p) { return p.plume.puffs(); })
      .def_property_readonly("time_s", [](const PuffPlumeWithWalls& p) { return p.plume.time_s(); })
      .def_property_readonly("warmup_s", [](const PuffPlumeWithWalls& p) { return p.plume.warmup_s(); });

  py::class_<EnvConfig> config(m, "EnvConfig");
  config.def(py::init([](const py::kwargs& kwargs) { return from_kwargs(kwargs); }))
      .def_static("preset", &EnvConfig::preset, py::arg("name"))
      .def_static("preset_names", &EnvConfig::preset_names)
      .def("at_size", &EnvConfig::at_size, py::arg("height"), py::arg("width"), py::arg("cell_m"),
           "This world as a site of height x width cells of cell_m metres: the same plume in metres, random walls as "
           "often and as long, never cutting a free cell off, the start and success distances in metres, an "
           "episode length in proportion to height + width, and at finer cells the puff sub-steps that keep a puff's "
           "move per sub-step within a cell.")
      .def("validate", &EnvConfig::validate)
      .def("to_dict", &to_dict)
      .def_static("from_dict", [](const py::dict& d) { return from_kwargs(d); })
      .def("replace",
           [](const EnvConfig& c, const py::kwargs& kwargs) {
             EnvConfig out = c;
             for (const auto& [key, value] : kwargs) set_field(out, key.cast<std::string>(), value);
             out.validate();
             return out;
           })
      .def("__copy__", [](const EnvConfig& c) { return c; })
      .def("__deepcopy__", [](const EnvConfig& c, const py::dict&) { return c; })
      .def(
          "__eq__", [](const EnvConfig& a, const EnvConfig& b) { return a.movie == b.movie && to_dict(a).equal(to_dict(b)); },
          py::is_operator())  // NotImplemented, so == with another type is False, not TypeError
      .def("__repr__",
           [](const EnvConfig& c) {
             std::string out = "EnvConfig(";
             bool first = true;
             for (const auto& [key, value] : to_dict(c)) {
               if (value.is_none()) continue;
               out += (first ? "" : ", ") + key.cast<std::string>() + "=" + std::string(py::repr(value));
               first = false;
             }
             return out + ")";
           })
      .def(py::pickle(
          [](const EnvConfig& c) {
            return py::make_tuple(to_dict(c), c.movie ? py::cast(std::const_pointer_cast<Movie>(c.movie)) : py::none());
          },
          [](const py::tuple& state) {
            return from_kwargs(state[0].cast<py::dict>(), state[1].is_none() ? nullptr : state[1].cast<std::shared_ptr<Movie>>());
          }))
      .def_property(
          "movie", [](const EnvConfig& c) { return std::const_pointer_cast<Movie>(c.movie); },
          [](EnvConfig& c, const std::shared_ptr<Movie>& movie) { c.movie = movie; },
          "The recorded plume of plume = 'movie' (a Movie on this grid), or None; not in to_dict.")
      .def_property_readonly(
          "perturbed", &EnvConfig::perturbed,
          "Whether the world differs from the plume model the searchers reason with (a wind or sensor perturbation).")
      .def_property_readonly("channels", &EnvConfig::channels,
                             "Observation channels: 4, 5 with observation='belief', 6 with 'belief_distance'.")
      .def_property_readonly("obs_shape", [](const EnvConfig& c) { return py::make_tuple(c.channels(), c.height, c.width); });
  for (const FieldBinding& field : kFields) {
    const std::string name = field.name;
    config.def_property(
        field.name,
        [name](const EnvConfig& c) -> py::object {
          if (name == "fixed_walls") return wall_array(c.fixed_walls);  // the array, even when not in use
          return field_named(name).get(c);
        },
        [name](EnvConfig& c, const py::handle& value) { set_field(c, name, value); });
  }

  py::class_<Env>(m, "Env")
      .def(py::init([](const EnvConfig& config, std::optional<EnvConfig> model, const py::object& randomize) {
             return std::make_unique<Env>(config, nullptr, model, randomization_of(randomize));
           }),
           py::arg("config"), py::arg("model") = py::none(), py::arg("randomize") = py::none(),
           "model: the EnvConfig the belief channel and the teachers reason with (default: config as given). "
           "randomize: {field: (low, high)} drawn uniformly per episode from its seed (RANDOMIZABLE_FIELDS).")
      .def(
          "reset", [](Env& env, const py::handle& seed) { env.reset(to_u64(seed, "episode_seed")); }, py::arg("episode_seed"))
      .def(
          "step",
          [](Env& env, const py::handle& action) {
            const StepResult r = env.step(checked_action(action));
            return py::make_tuple(r.reward, r.terminated, r.truncated, r.success);
          },
          py::arg("action"), "Returns (reward, terminated, truncated, success).")
      .def_property_readonly(
          "obs",
          [](py::object self) {
            Env& env = self.cast<Env&>();
            return view(const_cast<float*>(env.obs()), {env.config().channels(), env.config().height, env.config().width}, self);
          })
      .def_property_readonly("config", &Env::config, "This episode's world (its randomized fields drawn).")
      .def_property_readonly("model", &Env::model)
      .def_property_readonly("randomize", [](const Env& env) { return ranges_dict(env.randomization()); })
      .def_property_readonly("walls", [](const Env& env) { return wall_array(env.walls()); })
      .def_property_readonly("source", [](const Env& env) { return cell_tuple(env.source()); })
      .def_property_readonly("start", [](const Env& env) { return cell_tuple(env.start()); })
      .def_property_readonly("position", [](const Env& env) { return cell_tuple(env.position()); })
      .def_property_readonly("wind_angle", &Env::wind_angle)
      .def_property_readonly("measured_wind_angle", &Env::measured_wind_angle,
                             "The wind direction measured at the latest reading (the true one unless perturbed).")
      .def_property_readonly("steps", &Env::steps)
      .def_property_readonly("done", &Env::done)
      .def_property_readonly("episode_seed", &Env::episode_seed)
      .def_property_readonly("last_reading", &Env::last_reading)
      .def("source_distance", &Env::source_distance, "BFS moves from the robot to the source (for shaping and analysis).")
      .def(
          "expected_reading",
          [](Env& env, int row, int col) {
            return env.expected_reading({row, col});
          },
          py::arg("row"), py::arg("col"))
      .def("expected_reading_field", &Env::expected_reading_field)
      .def_property_readonly("movie_frame", &Env::movie_frame, "The movie frame of this step (plume = 'movie').")
      .def(
          "record_movie", [](const Env& env, int frames) { return std::make_shared<Movie>(env.record_movie(frames)); },
          py::arg("frames"),
          "This episode's puff plume from its first reading, one frame per step with the wind at every cell: played as "
          "a movie world (source fixed at env.source), it gives this episode's readings.");

  py::class_<VecEnv>(m, "VecEnv")
      .def(py::init([](const EnvConfig& config, int num_envs, const py::handle& seed_in, const std::string& stream,
                       const py::object& buffer, bool track_distances, std::optional<EnvConfig> model,
                       const py::object& randomize) {
             config.validate();
             const Randomization randomization = randomization_of(randomize);
             const std::uint64_t seed = to_u64(seed_in, "seed");
             if (num_envs < 1) throw std::invalid_argument("num_envs must be >= 1, got " + std::to_string(num_envs));
             float* obs = buffer.is_none() ? nullptr : obs_buffer(buffer, config, num_envs);
             return std::make_unique<VecEnv>(config, num_envs, seed, parse(kStreams, "stream", stream), obs, track_distances,
                                             model, randomization);
           }),
           py::arg("config"), py::arg("num_envs"), py::arg("seed") = 0, py::arg("stream") = "train",
           py::arg("obs_buffer") = py::none(), py::arg("track_distances") = false, py::arg("model") = py::none(),
           py::arg("randomize") = py::none(), py::keep_alive<1, 6>())
      .def("reset", &VecEnv::reset, py::call_guard<py::gil_scoped_release>())
      .def("step", &step_vec, py::arg("actions"))
      .def_property_readonly("num_envs", &VecEnv::num_envs)
      .def_property_readonly("config", &VecEnv::config)
      .def_property_readonly("randomize", [](VecEnv& v) { return ranges_dict(v.env(0).randomization()); })
      .def_property_readonly("seed", &VecEnv::seed)
      .def_property_readonly("stream", [](const VecEnv& v) { return name_of(kStreams, v.stream()); })
      .def_property_readonly(
          "obs",
          [](py::object self) {
            VecEnv& v = self.cast<VecEnv&>();
            return view(v.obs(), {v.num_envs(), v.config().channels(), v.config().height, v.config().width}, self);
          })
      .def_property_readonly(
          "final_obs",
          [](py::object self) {
            VecEnv& v = self.cast<VecEnv&>();
            return view(v.final_obs(), {v.num_envs(), v.config().channels(), v.config().height, v.config().width}, self);
          })
      .def_property_readonly("rewards",
                             [](py::object self) {
                               VecEnv& v = self.cast<VecEnv&>();
                               return view(v.rewards(), {v.num_envs()}, self);
                             })
      .def_property_readonly("terminated",
                             [](py::object self) {
                               VecEnv& v = self.cast<VecEnv&>();
                               return bool_view(v.terminated(), v.num_envs(), self);
                             })
      .def_property_readonly("truncated",
                             [](py::object self) {
                               VecEnv& v = self.cast<VecEnv&>();
                               return bool_view(v.truncated(), v.num_envs(), self);
                             })
      .def_property_readonly("success",
                             [](py::object self) {
                               VecEnv& v = self.cast<VecEnv&>();
                               return bool_view(v.success(), v.num_envs(), self);
                             })
      .def_property_readonly("episode_steps",
                             [](py::object self) {
                               VecEnv& v = self.cast<VecEnv&>();
                               return view(v.episode_steps(), {v.num_envs()}, self);
                             })
      .def_property_readonly("episode_seeds",
                             [](py::object self) {
                               VecEnv& v = self.cast<VecEnv&>();
                               return view(v.episode_seeds(), {v.num_envs()}, self);
                             })
      .def_property_readonly("episodes_started",
                             [](py::object self) {
                               VecEnv& v = self.cast<VecEnv&>();
                               return view(v.episodes_started(), {v.num_envs()}, self);
                             })
      .def(
          "episode_seed_of",
          [](const VecEnv& v, int i, const py::handle& episode) { return v.episode_seed_of(i, to_u64(episode, "episode")); },
          py::arg("env_index"), py::arg("episode"))
      .def(
          "resume",
          [](VecEnv& v, const py::object& counts_in) {
            const py::array counts = py::array::ensure(counts_in);
            if (!counts || counts.ndim() != 1 || counts.shape(0) != v.num_envs() ||
                !py::isinstance<py::array_t<std::uint64_t>>(counts))
              throw std::invalid_argument("episodes_started must be a uint64 array of shape (" + std::to_string(v.num_envs()) +
                                          ",)");
            const auto contiguous = py::array_t<std::uint64_t, py::array::c_style>::ensure(counts);
            v.resume(contiguous.data());
          },
          py::arg("episodes_started"),
          "After a restart: with each env(i) reset to its episode episodes_started[i] - 1 and replayed, "
          "sets the episode counters and refreshes the per-env arrays.")
      .def_property_readonly("step_distances",
                             [](py::object self) {
                               VecEnv& v = self.cast<VecEnv&>();
                               if (!v.tracks_distances()) throw std::logic_error("VecEnv was made with track_distances=False");
                               return view(v.step_distances(), {v.num_envs()}, self);
                             })
      .def_property_readonly("distances",
                             [](py::object self) {
                               VecEnv& v = self.cast<VecEnv&>();
                               if (!v.tracks_distances()) throw std::logic_error("VecEnv was made with track_distances=False");
                               return view(v.distances(), {v.num_envs()}, self);
                             })
      .def(
          "env",
          [](VecEnv& v, int i) -> Env& {
            if (i < 0 || i >= v.num_envs())
              throw std::invalid_argument("env index must be in 0.." + std::to_string(v.num_envs() - 1) + ", got " +
                                          std::to_string(i));
            return v.env(i);
          },
          py::arg("index"), py::return_value_policy::reference_internal);

  m.def(
      "stream_episode_seed",
      [](const std::string& stream, const py::handle& seed, const py::handle& index) {
        return stream_episode_seed(parse(kStreams, "stream", stream), to_u64(seed, "seed"), to_u64(index, "index"));
      },
      py::arg("stream"), py::arg("seed"), py::arg("index"));
  m.def(
      "train_episode_seed",
      [](const py::handle& seed, const py::handle& env_index, const py::handle& episode) {
        return train_episode_seed(to_u64(seed, "seed"), to_u64(env_index, "env_index"), to_u64(episode, "episode"));
      },
      py::arg("seed"), py::arg("env_index"), py::arg("episode"));
  m.def(
      "seed_stream_of", [](std::uint64_t s) { return name_of(kStreams, seed_stream_of(s)); }, py::arg("episode_seed"));
  m.def(
      "segment_blocked",
      [](const py::handle& walls_in, std::pair<int, int> a, std::pair<int, int> b) {
        const WallMap walls = to_wall_map(walls_in);
        return segment_blocked(walls, checked_cell(walls, "a", a.first, a.second), checked_cell(walls, "b", b.first, b.second));
      },
      py::arg("walls"), py::arg("a"), py::arg("b"));
  m.def(
      "bfs_distances",
      [](const py::handle& walls_in, std::pair<int, int> from) {
        const WallMap walls = to_wall_map(walls_in);
        const Cell c = checked_cell(walls, "from", from.first, from.second);
        if (!is_free(walls, c)) throw std::invalid_argument("from must be a free cell");
        const std::vector<int> d = bfs_distances(walls, c);
        py::array_t<int> out({walls.rows(), walls.cols()});
        std::copy(d.begin(), d.end(), out.mutable_data());
        return out;
      },
      py::arg("walls"), py::arg("from_cell"), "BFS distances in moves; -1 where unreachable.");

  py::class_<Policy>(m, "Policy", "A C++ baseline searcher: begin_episode(env, seed) after env.reset, then act(env).")
      .def("begin_episode", &Policy::begin_episode, py::arg("env"), py::arg("seed"))
      .def("act", &Policy::act, py::arg("env"));
  m.def(
      "make_policy",
      [](const std::string& name, bool greedy_random_ties, std::optional<EnvConfig> model,
         const std::optional<std::vector<std::tuple<double, double, double>>>& hypotheses) {
        return make_policy(name, PolicyOptions{greedy_random_ties, std::move(model), hypotheses_of(hypotheses)});
      },
      py::arg("name"), py::arg("greedy_random_ties") = false, py::arg("model") = py::none(), py::arg("hypotheses") = py::none(),
      "A baseline; model: the EnvConfig the infotaxis searchers reason with (default: the Env's model); hypotheses: "
      "[(release_scale, wind_offset_deg, background), ...], a prior their belief marginalises over (default: the model as it "
      "is).");
  m.def("policy_names", &policy_names);
  m.def("policy_seed", &policy_seed, py::arg("episode_seed"));
  m.def(
      "evaluate_baseline",
      [](const std::string& name, const EnvConfig& config, const py::object& seeds_in, bool greedy_random_ties,
         std::optional<EnvConfig> model, const py::object& randomize,
         const std::optional<std::vector<std::tuple<double, double, double>>>& hypotheses) {
        config.validate();
        if (model) model->validate();
        const Randomization randomization = randomization_of(randomize);  // checked against config by the Env
        const std::vector<std::uint64_t> seeds = seed_vector(seeds_in);
        auto policy = make_policy(name, PolicyOptions{greedy_random_ties, std::move(model), hypotheses_of(hypotheses)});
        std::vector<EpisodeOutcome> outcomes;
        {
          py::gil_scoped_release release;
          outcomes = evaluate_policy(config, *policy, seeds, randomization);
        }
        const auto n = static_cast<py::ssize_t>(outcomes.size());
        py::array_t<double> reward(n);
        py::array_t<std::int32_t> steps(n);
        py::array_t<bool> success(n), crashed(n);
        for (py::ssize_t i = 0; i < n; ++i) {
          reward.mutable_at(i) = outcomes[static_cast<std::size_t>(i)].reward;
          steps.mutable_at(i) = outcomes[static_cast<std::size_t>(i)].steps;
          success.mutable_at(i) = outcomes[static_cast<std::size_t>(i)].success;
          crashed.mutable_at(i) = outcomes[static_cast<std::size_t>(i)].crashed;
        }
        py::dict out;
        out["reward"] = reward;
        out["steps"] = steps;
        out["success"] = success;
        out["crashed"] = crashed;
        return out;
      },
      py::arg("name"), py::arg("config"), py::arg("episode_seeds"), py::arg("greedy_random_ties") = false,
      py::arg("model") = py::none(), py::arg("randomize") = py::none(), py::arg("hypotheses") = py::none(),
      "Plays one episode per seed with a C++ baseline; returns per-episode reward, steps, success, crashed. "
      "randomize: as Env's; hypotheses: as make_policy's.");

  py::class_<ReadingSearcher>(
      m, "ReadingSearcher",
      "Infotaxis, space-aware infotaxis, the sweep or the walk driven by a robot's own map, wind and readings.")
      .def(py::init<const std::string&>(), py::arg("name"))
      .def(
          "begin",
          [](ReadingSearcher& s, const EnvConfig& config, const py::handle& walls, std::pair<int, int> start, double wind_angle,
             const std::optional<std::vector<std::tuple<double, double, double>>>& hypotheses) {
            s.begin(config, to_wall_map(walls, "walls"), {start.first, start.second}, wind_angle, hypotheses_of(hypotheses));
          },
          py::arg("config"), py::arg("walls"), py::arg("start"), py::arg("wind_angle"), py::arg("hypotheses") = py::none(),
          "A new search from `start` on the map `walls` (H x W, 1 a wall) with the measured wind angle (radians).")
      .def(
          "next_move",
          [](ReadingSearcher& s, std::pair<int, int> position, double reading) {
            return s.next_move({position.first, position.second}, reading);
          },
          py::arg("position"), py::arg("reading"),
          "The reading measured at `position`: the next move (0 up, 1 down, 2 left, 3 right).")
      .def_property_readonly("posterior", [](const ReadingSearcher& s) { return field_array(s.posterior(), s.width()); })
      .def("entropy_bits", &ReadingSearcher::entropy_bits);

  m.def(
      "greedy_move",
      [](const py::handle& walls, std::pair<int, int> position, const std::array<double, kNumActions>& readings) {
        return greedy_move(to_wall_map(walls, "walls"), {position.first, position.second}, readings);
      },
      py::arg("walls"), py::arg("position"), py::arg("readings"),
      "The paper's greedy from a robot's readings at its free neighbours (readings[a]: the count at the cell "
      "move a leads to; ignored where that is a wall or off the map): the move to the highest, ties to the first.");

  py::class_<SourceBelief>(m, "SourceBelief", "The infotaxis posterior over source cells.")
      .def(py::init<>())
      .def(
          "reset",
          [](SourceBelief& b, Env& env, const std::optional<std::vector<std::tuple<double, double, double>>>& hypotheses) {
            b.reset(env.config(), env.walls(), env.start(), env.wind_angle(), hypotheses_of(hypotheses));
          },
          py::arg("env"), py::arg("hypotheses") = py::none(), py::keep_alive<1, 2>(),
          "The prior at the env's start (at any step of its episode), with its true wind; hypotheses: as make_policy's.")
      .def_property_readonly("hypothesis_probabilities", &SourceBelief::hypothesis_probabilities)
      .def(
          "observe",
          [](SourceBelief& b, int row, int col, int reading) {
            b.observe({row, col}, reading);
          },
          py::arg("row"), py::arg("col"), py::arg("reading"))
      .def_property_readonly("probabilities", [](const SourceBelief& b) { return field_array(b.probabilities(), b.width()); })
      .def(
          "set_probabilities",
          [](SourceBelief& b, const py::array_t<double, py::array::c_style | py::array::forcecast>& p) {
            b.set_probabilities(std::vector<double>(p.data(), p.data() + p.size()));
          },
          py::arg("probabilities"))
      .def("entropy_bits", &SourceBelief::entropy_bits)
      .def(
          "lambda_at",
          [](SourceBelief& b, int row, int col) {
            // The C++ column is cached: zero here the sources ruled out since it was computed.
            std::vector<double> lambda = b.lambda_at({row, col});
            for (std::size_t i = 0; i < lambda.size(); ++i)
              if (b.joint()[i] <= 0.0) lambda[i] = 0.0;
            return field_array(lambda, b.width());  // one H x W block per hypothesis, stacked
          },
          py::arg("row"), py::arg("col"))
      .def(
          "score_move",
          [](SourceBelief& b, int row, int col) {
            const MoveScores s = score_move(b, {row, col});
            py::dict out;
            out["expected_entropy"] = s.expected_entropy;
            out["expected_space_aware"] = s.expected_space_aware;
            out["p_found"] = s.p_found;
            return out;
          },
          py::arg("row"), py::arg("col"));
}
