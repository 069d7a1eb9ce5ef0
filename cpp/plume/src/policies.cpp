#include "plume/policies.hpp"

#include <algorithm>
#include <cmath>
#include <limits>
#include <stdexcept>
#include <string>

namespace plume {
namespace {

constexpr std::uint64_t kPolicyStream = 0x706f6c6963795f5fULL;
constexpr double kLn2 = 0.69314718055994530941723212145818;

class RandomPolicy final : public Policy {
 public:
  void begin_episode(Env&, std::uint64_t seed) override { rng_.reseed(seed); }
  int act(Env&) override { return static_cast<int>(rng_.below(kNumActions)); }

 private:
  Rng rng_;
};

// The paper's gradient ascent: sample a reading at each free neighbour, move to the highest.
class GreedyPolicy final : public Policy {
 public:
  explicit GreedyPolicy(bool random_ties) : random_ties_(random_ties) {}
  void begin_episode(Env&, std::uint64_t seed) override { rng_.reseed(seed); }
  int act(Env& env) override {
    // Its samples go through the world's sensor too (gain, background, dropouts; exactly lambda
    // when the world is unperturbed).
    const EnvConfig& c = env.config();
    std::array<double, kNumActions> readings{};
    for (int a = 0; a < kNumActions; ++a) {
      const Cell n = moved(env.position(), a);
      if (!is_free(env.walls(), n)) continue;
      int reading = rng_.poisson(c.sensor_gain * env.expected_reading(n) + c.sensor_background);
      if (c.sensor_dropout > 0.0 && rng_.uniform() < c.sensor_dropout) reading = 0;
      readings[static_cast<std::size_t>(a)] = reading;
    }
    return greedy_move(env.walls(), env.position(), readings, random_ties_ ? &rng_ : nullptr);
  }

 private:
  bool random_ties_;
  Rng rng_;
};

// Knows the source: follows a BFS shortest path around the walls.
class OraclePolicy final : public Policy {
 public:
  void begin_episode(Env& env, std::uint64_t) override { distance_ = bfs_distances(env.walls(), env.source()); }
  int act(Env& env) override {
    const int width = env.config().width;
    if (distance_.size() != static_cast<std::size_t>(env.config().cells()))
      throw std::logic_error("oracle: call begin_episode(env, seed) after env.reset() first");
    const Cell p = env.position();
    const int here = distance_[static_cast<std::size_t>(p.row * width + p.col)];
    for (int a = 0; a < kNumActions; ++a) {
      const Cell n = moved(p, a);
      if (is_free(env.walls(), n) && distance_[static_cast<std::size_t>(n.row * width + n.col)] == here - 1) return a;
    }
    throw std::logic_error("oracle: no shortest-path move from the current cell");
  }

 private:
  std::vector<int> distance_;
};

// The simulator's infotaxis: a ReadingSearcher fed with the Env's walls, wind and readings.
class InfotaxisPolicy final : public Policy {
 public:
  InfotaxisPolicy(const std::string& name, std::optional<EnvConfig> model, std::vector<PlumeHypothesis> hypotheses)
      : searcher_(name), model_(std::move(model)), hypotheses_(std::move(hypotheses)) {}
  // What the robot has: its map, its start, the wind it measured there, and the model.
  void begin_episode(Env& env, std::uint64_t) override {
    searcher_.begin(model_ ? *model_ : env.model(), env.walls(), env.position(), env.measured_wind_angle(), hypotheses_);
  }
  int act(Env& env) override { return searcher_.next_move(env.position(), env.last_reading()); }

 private:
  ReadingSearcher searcher_;
  std::optional<EnvConfig> model_;
  std::vector<PlumeHypothesis> hypotheses_;
};

}  // namespace

const std::vector<std::string>& policy_names() {
  static const std::vector<std::string> names = {
      "random", "greedy", "oracle", "infotaxis", "space_aware_infotaxis", "sweep_infotaxis", "walk_infotaxis"};
  return names;
}

std::unique_ptr<Policy> make_policy(const std::string& name, const PolicyOptions& options) {
  if (name == "random") return std::make_unique<RandomPolicy>();
  if (name == "greedy") return std::make_unique<GreedyPolicy>(options.greedy_random_ties);
  if (name == "oracle") return std::make_unique<OraclePolicy>();
  if (name == "infotaxis" || name == "space_aware_infotaxis" || name == "sweep_infotaxis" || name == "walk_infotaxis")
    return std::make_unique<InfotaxisPolicy>(name, options.model, options.hypotheses);
  throw std::invalid_argument("unknown policy '" + name +
                              "': expected one of random, greedy, oracle, infotaxis, space_aware_infotaxis, sweep_infotaxis, "
                              "walk_infotaxis");
}

std::uint64_t policy_seed(std::uint64_t episode_seed) { return splitmix64(episode_seed ^ kPolicyStream); }

MoveScores score_move(SourceBelief& belief, Cell cell) {
  const std::vector<double>& b = belief.probabilities();
  const std::vector<double>& joint = belief.joint();
  const std::vector<double>& lambda = belief.lambda_at(cell);
  const int width = belief.width();
  const std::size_t cells = b.size();
  // D is the distance the robot must walk, around the walls (Loisy and Eloy's domain has none): the
  // Manhattan distance counts a candidate behind a wall as near, and cost 3.8 points of success
  // on all_random (docs/baselines.md).
  std::vector<int> walk;
  if (belief.has_walls()) walk = bfs_distances(belief.walls(), cell);
  MoveScores out;
  // Live cells (the search goes on if the source is there) and, for each, its live (hypothesis,
  // cell) pairs, one cell's pairs side by side: a reading's likelihood is per pair, its entropy
  // and distance per cell.
  std::vector<double> distance;
  std::vector<std::size_t> pair_index, pair_cell;
  std::vector<double> pmf;
  double lambda_max = 0.0, p_continue = 0.0;
  for (std::size_t i = 0; i < cells; ++i) {
    if (b[i] <= 0.0) continue;
    const Cell s{static_cast<int>(i) / width, static_cast<int>(i) % width};
    const int d = manhattan(s, cell);
    if (d <= belief.success_distance()) {
      out.p_found += b[i];
      continue;
    }
    // Only a belief set by hand can hold a candidate the robot cannot walk to.
    distance.push_back(walk.empty() || walk[i] == kUnreachable ? d : walk[i]);
    p_continue += b[i];
    for (std::size_t k = i; k < joint.size(); k += cells) {
      if (joint[k] <= 0.0) continue;
      pair_index.push_back(k);
      pair_cell.push_back(distance.size() - 1);
      pmf.push_back(std::exp(-lambda[k]));  // P(reading 0), advanced to P(reading) below
      lambda_max = std::max(lambda_max, lambda[k]);
    }
  }
  if (distance.empty()) return out;
  // Readings beyond this bound carry less than ~1e-12 of the predictive mass.
  const int k_max = static_cast<int>(lambda_max + 12.0 * std::sqrt(lambda_max) + 30.0);
  double covered = 0.0;
  // A reading k of predictive probability p_k, whose posterior sums sum_w_ln_w = sum_s w ln w over
  // w = P(reading k and source at s), and weighted_distance = sum_s w D_s.
  const auto add_reading = [&](double p_k, double sum_w_ln_w, double weighted_distance) {
    covered += p_k;
    const double entropy = std::max(0.0, std::log2(p_k) - sum_w_ln_w / (p_k * kLn2));
    out.expected_entropy += p_k * entropy;
    out.expected_space_aware += p_k * std::log2(weighted_distance / p_k + std::exp2(entropy - 1.0) - 0.5);
  };
  if (pair_index.size() == distance.size()) {
    // One (hypothesis, cell) pair per live cell (the single hypothesis of the exact model):
    // ln w = ln P(s) - lambda + k ln lambda - ln k!, so sum w ln w comes from running sums, with
    // no logarithm per cell and reading. This is what keeps a decision linear in the cells at a
    // few operations each.
    const std::size_t n = pmf.size();
    std::vector<double> w(n), lambda_of(n), log_prior_less_lambda(n), log_lambda(n);
    for (std::size_t j = 0; j < n; ++j) {
      const double l = lambda[pair_index[j]], p = joint[pair_index[j]];
      lambda_of[j] = l;
      w[j] = p * pmf[j];
      log_prior_less_lambda[j] = std::log(p) - l;
      log_lambda[j] = l > 0.0 ? std::log(l) : 0.0;  // where lambda is 0, w is 0 for every k > 0
    }
    for (int k = 0; k <= k_max && covered < p_continue * (1.0 - 1e-12); ++k) {
      double p_k = 0.0, sum_base = 0.0, sum_log_lambda = 0.0, weighted_distance = 0.0;
      for (std::size_t j = 0; j < n; ++j) {
        if (k > 0) w[j] *= lambda_of[j] / k;
        p_k += w[j];
        sum_base += w[j] * log_prior_less_lambda[j];
        sum_log_lambda += w[j] * log_lambda[j];
        weighted_distance += w[j] * distance[j];
      }
      if (p_k <= 0.0) continue;
      add_reading(p_k, sum_base + k * sum_log_lambda - std::lgamma(k + 1.0) * p_k, weighted_distance);
    }
    return out;
  }
  // Several hypotheses: a cell's w sums over its pairs, and its logarithm is taken per cell.
  for (int k = 0; k <= k_max && covered < p_continue * (1.0 - 1e-12); ++k) {
    if (k > 0)
      for (std::size_t j = 0; j < pmf.size(); ++j) pmf[j] *= lambda[pair_index[j]] / k;
    double p_k = 0.0, sum_w_ln_w = 0.0, weighted_distance = 0.0;
    double w = 0.0;  // P(reading k and source at the current cell), summed over its pairs
    for (std::size_t j = 0; j < pmf.size(); ++j) {
      w += joint[pair_index[j]] * pmf[j];
      if (j + 1 < pmf.size() && pair_cell[j + 1] == pair_cell[j]) continue;
      if (w > 0.0) {
        p_k += w;
        sum_w_ln_w += w * std::log(w);
        weighted_distance += w * distance[pair_cell[j]];
      }
      w = 0.0;
    }
    if (p_k > 0.0) add_reading(p_k, sum_w_ln_w, weighted_distance);
  }
  return out;
}

void CellColumns::clear() {
  slot_of_cell_.clear();
  cell_of_slot_.clear();
  columns_.clear();
  slot_used_.clear();
  uses_ = 0;
}

const Eigen::VectorXd* CellColumns::find(std::size_t cells, int cell) {
  if (slot_of_cell_.size() != cells) {
    clear();
    slot_of_cell_.assign(cells, -1);
    columns_.reserve(static_cast<std::size_t>(capacity_));  // a column returned stays where it is
  }
  const int slot = slot_of_cell_[static_cast<std::size_t>(cell)];
  if (slot < 0) return nullptr;
  slot_used_[static_cast<std::size_t>(slot)] = ++uses_;
  return &columns_[static_cast<std::size_t>(slot)];
}

Eigen::VectorXd& CellColumns::add(int cell) {
  std::size_t slot = columns_.size();
  if (columns_.size() < static_cast<std::size_t>(capacity_)) {
    columns_.emplace_back();
    cell_of_slot_.push_back(-1);
    slot_used_.push_back(0);
  } else {
    slot = static_cast<std::size_t>(std::min_element(slot_used_.begin(), slot_used_.end()) - slot_used_.begin());
    slot_of_cell_[static_cast<std::size_t>(cell_of_slot_[slot])] = -1;
  }
  cell_of_slot_[slot] = cell;
  slot_of_cell_[static_cast<std::size_t>(cell)] = static_cast<int>(slot);
  slot_used_[slot] = ++uses_;
  return columns_[slot];
}

namespace {

// P(reading 0 at `cell`, and the source not found there | pair), per (hypothesis, source) pair. A
// pair ruled out when the column is computed has lambda 0 here, and P(pair) 0 ever after.
const Eigen::VectorXd& silent_column(CellColumns& kept, SourceBelief& belief, Cell cell) {
  const std::size_t cells = belief.probabilities().size();
  const int width = belief.width();
  const int c = cell.row * width + cell.col;
  if (const Eigen::VectorXd* column = kept.find(cells, c)) return *column;
  const std::vector<double>& lambda = belief.lambda_at(cell);
  Eigen::VectorXd& column = kept.add(c);
  column.resize(static_cast<Eigen::Index>(lambda.size()));
  for (std::size_t k = 0; k < lambda.size(); ++k) {
    const int i = static_cast<int>(k % cells);
    const bool found = manhattan({i / width, i % width}, cell) <= belief.success_distance();
    column[static_cast<Eigen::Index>(k)] = found ? 0.0 : std::exp(-lambda[k]);
  }
  return column;
}

// P(an event at `cell` | pair): 1 - its silent column, times the walking distance from `cell` to
// the pair's source (0 where none).
const Eigen::VectorXd& tracking_column(CellColumns& kept, CellColumns& silent, SourceBelief& belief, Cell cell) {
  const std::size_t cells = belief.probabilities().size();
  const int c = cell.row * belief.width() + cell.col;
  if (const Eigen::VectorXd* column = kept.find(cells, c)) return *column;
  const Eigen::VectorXd& quiet = silent_column(silent, belief, cell);
  const std::vector<int> distance = bfs_distances(belief.walls(), cell);
  Eigen::VectorXd& column = kept.add(c);
  column.resize(quiet.size());
  for (Eigen::Index k = 0; k < quiet.size(); ++k)
    column[k] = (1.0 - quiet[k]) * std::max(0, distance[static_cast<std::size_t>(k) % cells]);
  return column;
}

int move_between(Cell from, Cell to) {
  for (int a = 0; a < kNumActions; ++a)
    if (moved(from, a) == to) return a;
  throw std::logic_error("no move leads from (" + std::to_string(from.row) + ", " + std::to_string(from.col) + ") to (" +
                         std::to_string(to.row) + ", " + std::to_string(to.col) + ")");
}

[[noreturn]] void walled_in(Cell position) {
  throw std::logic_error("the robot is walled in at (" + std::to_string(position.row) + ", " + std::to_string(position.col) +
                         ")");
}

// The programme of BlindSweep and BlindWalk: walks from `position` grown a move at a time, keeping
// at each length the cheapest walk ending in each cell (of equal costs, the first found, moves in
// the order up, down, left, right) and at most `beam` of them. A walk's cost is S_1 + ... +
// S_length, plus `tracking_weight` times the expected walking distance from the cell of its first
// event to the source (`tracking`'s columns; none needed at weight 0). Returns the cheapest walk
// of `length` moves, its cells from `position` on.
std::vector<Cell> cheapest_walk(SourceBelief& belief, Cell position, int length, std::size_t beam, double tracking_weight,
                                CellColumns& silent, CellColumns* tracking) {
  const std::vector<double>& joint = belief.joint();
  const std::size_t cells = belief.probabilities().size();
  const int width = belief.width();
  const auto pairs = static_cast<Eigen::Index>(joint.size());
  struct Walk {
    Cell end;
    double cost;
    Eigen::Index parent;  // in the walks kept one move shorter
  };
  std::vector<Walk> walks{{position, 0.0, -1}}, children, kept;
  // One column per walk: P(pair and no event on the walk), 0 for a pair ruled out.
  Eigen::MatrixXd survival = Eigen::Map<const Eigen::VectorXd>(joint.data(), pairs), grown;
  std::vector<std::vector<Walk>> history;  // the walks kept at each length
  std::vector<std::size_t> order;
  std::vector<char> ends(cells, 0);
  for (int moves = 0; moves < length; ++moves) {
    children.clear();
    for (std::size_t w = 0; w < walks.size(); ++w) {
      const auto walk_survival = survival.col(static_cast<Eigen::Index>(w));
      for (int a = 0; a < kNumActions; ++a) {
        const Cell next = moved(walks[w].end, a);
        if (!is_free(belief.walls(), next)) continue;
        double cost = walks[w].cost + walk_survival.dot(silent_column(silent, belief, next));
        if (tracking_weight != 0.0) cost += tracking_weight * walk_survival.dot(tracking_column(*tracking, silent, belief, next));
        children.push_back({next, cost, static_cast<Eigen::Index>(w)});
      }
    }
    if (children.empty()) walled_in(position);
    order.resize(children.size());
    for (std::size_t i = 0; i < order.size(); ++i) order[i] = i;
    std::stable_sort(order.begin(), order.end(),
                     [&](std::size_t x, std::size_t y) { return children[x].cost < children[y].cost; });
    kept.clear();
    for (const std::size_t i : order) {
      char& seen = ends[static_cast<std::size_t>(children[i].end.row * width + children[i].end.col)];
      if (!seen && kept.size() < beam) kept.push_back(children[i]);
      seen = 1;
    }
    for (const Walk& child : children) ends[static_cast<std::size_t>(child.end.row * width + child.end.col)] = 0;
    grown.resize(pairs, static_cast<Eigen::Index>(kept.size()));
    for (std::size_t i = 0; i < kept.size(); ++i)
      grown.col(static_cast<Eigen::Index>(i)) =
          survival.col(kept[i].parent).cwiseProduct(silent_column(silent, belief, kept[i].end));
    history.push_back(kept);
    walks.swap(kept);
    survival.swap(grown);
  }
  std::vector<Cell> walk(static_cast<std::size_t>(length) + 1, position);
  Eigen::Index k = 0;  // the cheapest: kept in order of cost
  for (std::size_t moves = history.size(); moves-- > 0;) {
    walk[moves + 1] = history[moves][static_cast<std::size_t>(k)].end;
    k = history[moves][static_cast<std::size_t>(k)].parent;
  }
  return walk;
}

}  // namespace

void BlindSweep::reset() { silent_.clear(); }

int BlindSweep::first_move(SourceBelief& belief, Cell position) {
  const std::vector<Cell> walk =
      cheapest_walk(belief, position, kHorizon, std::numeric_limits<std::size_t>::max(), 0.0, silent_, nullptr);
  return move_between(walk[0], walk[1]);
}

void BlindWalk::reset() {
  silent_.clear();
  tracking_.clear();
  route_.clear();
  reached_ = 0;
}

int BlindWalk::next_move(SourceBelief& belief, Cell position) {
  for (std::size_t m = reached_ + 1; m < route_.size() && m <= reached_ + 2; ++m)
    if (route_[m] == position) {
      reached_ = m;
      break;
    }
  if (reached_ + 1 < route_.size()) {
    const Cell next = route_[reached_ + 1];
    if (manhattan(position, next) == 1) return move_between(position, next);
    if (manhattan(position, next) == 2)  // a step off: back onto the walk
      for (int a = 0; a < kNumActions; ++a)
        if (is_free(belief.walls(), moved(position, a)) && manhattan(moved(position, a), next) == 1) return a;
  }
  plan(belief, position);
  return move_between(route_[0], route_[1]);
}

void BlindWalk::plan(SourceBelief& belief, Cell position) {
  route_ = cheapest_walk(belief, position, kLength, kBeam, kTrackingWeight, silent_, &tracking_);
  reached_ = 0;
}

ReadingSearcher::ReadingSearcher(const std::string& name)
    : space_aware_(name != "infotaxis"),
      among_walls_(name == "sweep_infotaxis" || name == "walk_infotaxis" ? BlindPhase::kSweep : BlindPhase::kScored),
      in_the_open_(name == "walk_infotaxis" ? BlindPhase::kWalk : among_walls_) {
  if (name != "infotaxis" && name != "space_aware_infotaxis" && name != "sweep_infotaxis" && name != "walk_infotaxis")
    throw std::invalid_argument("searcher must be infotaxis, space_aware_infotaxis, sweep_infotaxis or walk_infotaxis, got '" +
                                name + "'");
}

void ReadingSearcher::begin(const EnvConfig& config, const WallMap& walls, Cell start, double wind_angle,
                            const std::vector<PlumeHypothesis>& hypotheses) {
  config.validate();
  if (walls.rows() != config.height || walls.cols() != config.width)
    throw std::invalid_argument("walls must be height x width = " + std::to_string(config.height) + " x " +
                                std::to_string(config.width) + ", got " + std::to_string(walls.rows()) + " x " +
                                std::to_string(walls.cols()));
  if ((walls > 1).any()) throw std::invalid_argument("walls must hold only 0 (free) and 1 (wall)");
  if (!is_free(walls, start))
    throw std::invalid_argument("start (" + std::to_string(start.row) + ", " + std::to_string(start.col) +
                                ") must be a free cell of the map");
  if (!std::isfinite(wind_angle)) throw std::invalid_argument("wind_angle must be finite, got " + std::to_string(wind_angle));
  walls_ = walls;
  belief_.reset(config, walls_, start, wind_angle, hypotheses);
  blind_sweep_.reset();
  blind_walk_.reset();
  blind_phase_ = belief_.has_walls() ? among_walls_ : in_the_open_;
  plume_met_ = false;
}

int ReadingSearcher::next_move(Cell position, double reading) {
  if (walls_.size() == 0) throw std::logic_error("ReadingSearcher: call begin(config, walls, start, wind_angle) first");
  if (!is_free(walls_, position))
    throw std::invalid_argument("position (" + std::to_string(position.row) + ", " + std::to_string(position.col) +
                                ") is off the map or on a wall");
  if (!std::isfinite(reading) || reading < 0.0 || reading != std::floor(reading) || reading > kMaxExpectedReading * 10)
    throw std::invalid_argument("reading must be a whole count in 0..1e7, got " + std::to_string(reading));
  belief_.observe(position, static_cast<int>(reading));
  if (!plume_met_ && reading > 0.0) {
    plume_met_ = true;
    // The plans are no longer used: their columns (tens of MB a search at 40 x 40) are freed for
    // the rest of the search, which matters to the many searchers a teacher keeps.
    blind_sweep_.reset();
    blind_walk_.reset();
  }
  int moves[kNumActions], n = 0;
  for (int a = 0; a < kNumActions; ++a)
    if (is_free(walls_, moved(position, a))) moves[n++] = a;
  if (n == 0)
    throw std::logic_error("the robot is walled in at (" + std::to_string(position.row) + ", " + std::to_string(position.col) +
                           ")");
  if (!plume_met_ && blind_phase_ == BlindPhase::kSweep) return blind_sweep_.first_move(belief_, position);
  if (!plume_met_ && blind_phase_ == BlindPhase::kWalk) return blind_walk_.next_move(belief_, position);
  // Ties (for instance every move scoring 0 once the posterior is certain) go to the move more
  // likely to end the search, then to the first in action order.
  int best = moves[0];
  double best_score = std::numeric_limits<double>::infinity(), best_found = -1.0;
  for (int i = 0; i < n; ++i) {
    const MoveScores s = score_move(belief_, moved(position, moves[i]));
    const double score = space_aware_ ? s.expected_space_aware : s.expected_entropy;
    const bool tie = std::fabs(score - best_score) <= 1e-12 * std::max(1.0, std::fabs(score));
    if ((!tie && score < best_score) || (tie && s.p_found > best_found)) {
      best_score = score;
      best_found = s.p_found;
      best = moves[i];
    }
  }
  return best;
}

int greedy_move(const WallMap& walls, Cell position, const std::array<double, kNumActions>& readings, Rng* tie_breaker) {
  if (!is_free(walls, position))
    throw std::invalid_argument("position (" + std::to_string(position.row) + ", " + std::to_string(position.col) +
                                ") is off the map or on a wall");
  int best_action = -1, ties = 0;
  double best_reading = -1.0;
  for (int a = 0; a < kNumActions; ++a) {
    if (!is_free(walls, moved(position, a))) continue;
    const double reading = readings[static_cast<std::size_t>(a)];
    if (!std::isfinite(reading) || reading < 0.0)
      throw std::invalid_argument("readings[" + std::to_string(a) + "] (a free neighbour's) must be a finite count >= 0, got " +
                                  std::to_string(reading));
    if (reading > best_reading) {
      best_reading = reading;
      best_action = a;
      ties = 1;
    } else if (reading == best_reading && tie_breaker != nullptr && tie_breaker->below(static_cast<std::uint32_t>(++ties)) == 0) {
      best_action = a;  // reservoir sampling: each tied move kept with probability 1/ties
    }
  }
  if (best_action < 0) throw std::logic_error("greedy: the robot is walled in");
  return best_action;
}

std::vector<EpisodeOutcome> evaluate_policy(const EnvConfig& config, Policy& policy,
                                            const std::vector<std::uint64_t>& episode_seeds, const Randomization& randomization) {
  Env env(config, nullptr, std::nullopt, randomization);
  std::vector<EpisodeOutcome> outcomes;
  outcomes.reserve(episode_seeds.size());
  for (const std::uint64_t seed : episode_seeds) {
    env.reset(seed);
    policy.begin_episode(env, policy_seed(seed));
    EpisodeOutcome outcome;
    for (;;) {
      const StepResult r = env.step(policy.act(env));
      outcome.reward += r.reward;
      if (r.terminated || r.truncated) {
        outcome.success = r.success;
        outcome.crashed = r.terminated && !r.success;
        break;
      }
    }
    outcome.steps = env.steps();
    outcomes.push_back(outcome);
  }
  return outcomes;
}

}  // namespace plume
