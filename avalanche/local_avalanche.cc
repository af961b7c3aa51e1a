#include "avalanche/local_avalanche.h"

#include <algorithm>
#include <cmath>
#include <limits>
#include <numeric>
#include <stdexcept>
#include <unordered_map>

#include "util/option_util.h"

namespace fringe {
namespace {

constexpr double kNaN = std::numeric_limits<double>::quiet_NaN();
constexpr double kPi = 3.14159265358979323846;

// Union-find with path halving and union by size.
class UnionFind {
 public:
  explicit UnionFind(size_t n) : parent_(n), size_(n, 1) {
    std::iota(parent_.begin(), parent_.end(), 0u);
  }
  uint32_t Find(uint32_t x) {
    while (parent_[x] != x) {
      parent_[x] = parent_[parent_[x]];
      x = parent_[x];
    }
    return x;
  }
  void Union(uint32_t a, uint32_t b) {
    a = Find(a);
    b = Find(b);
    if (a == b) return;
    if (size_[a] < size_[b]) std::swap(a, b);
    parent_[b] = a;
    size_[a] += size_[b];
  }

 private:
  std::vector<uint32_t> parent_;
  std::vector<uint32_t> size_;
};

inline int64_t IntegerAt(const Table& table,
                         const std::vector<double>& column,
                         size_t r,
                         const char* name) {
  const double v = column[r];
  if (std::fabs(v) <= 9e15 && v == std::trunc(v)) return static_cast<int64_t>(v);
  if (std::isnan(v)) throw std::runtime_error(table.Where(r, name) + ": the value is missing");
  throw std::runtime_error(table.Where(r, name) + ": " + FormatValue(v) + " is not an integer");
}

// Slope b of the least-squares line y = a + b x over rows where both are known; 0 when x does
// not vary.
double FitSlope(const std::vector<double>& x, const std::vector<double>& y) {
  double n = 0, sx = 0, sy = 0;
  for (size_t i = 0; i < x.size(); ++i) {
    if (std::isnan(x[i]) || std::isnan(y[i])) continue;
    n += 1;
    sx += x[i];
    sy += y[i];
  }
  if (n < 2) return 0.0;
  const double mx = sx / n, my = sy / n;
  double sxx = 0, sxy = 0;
  for (size_t i = 0; i < x.size(); ++i) {
    if (std::isnan(x[i]) || std::isnan(y[i])) continue;
    sxx += (x[i] - mx) * (x[i] - mx);
    sxy += (x[i] - mx) * (y[i] - my);
  }
  return sxx > 0 ? sxy / sxx : 0.0;
}

}  // namespace

std::string ToString(Criterion criterion) {
  switch (criterion) {
    case Criterion::kRotation:
      return "rotation";
    case Criterion::kDisplacement:
      return "displacement";
    case Criterion::kEnergyDrop:
      return "energy_drop";
    case Criterion::kEnergyRise:
      return "energy_rise";
    case Criterion::kPressureDrop:
      return "pressure_drop";
    case Criterion::kPressureRise:
      return "pressure_rise";
  }
  return "?";
}

const std::vector<Criterion>& AllCriteria() {
  static const std::vector<Criterion> kAll = {Criterion::kRotation,     Criterion::kDisplacement,
                                              Criterion::kEnergyDrop,   Criterion::kEnergyRise,
                                              Criterion::kPressureDrop, Criterion::kPressureRise};
  return kAll;
}

Criterion CriterionFromString(const std::string& name) {
  std::string known;
  for (Criterion c : AllCriteria()) {
    if (ToString(c) == name) return c;
    known += (known.empty() ? "" : ", ") + ToString(c);
  }
  throw std::invalid_argument("unknown criterion '" + name + "' (known: " + known + ")");
}

std::string ToString(ThresholdMode mode) {
  switch (mode) {
    case ThresholdMode::kAbsolute:
      return "absolute";
    case ThresholdMode::kMedian:
      return "median";
    case ThresholdMode::kQuantile:
      return "quantile";
  }
  return "?";
}

ThresholdMode ThresholdModeFromString(const std::string& name) {
  for (ThresholdMode m :
       {ThresholdMode::kAbsolute, ThresholdMode::kMedian, ThresholdMode::kQuantile}) {
    if (ToString(m) == name) return m;
  }
  throw std::invalid_argument("unknown threshold mode '" + name +
                              "' (known: absolute, median, quantile)");
}

std::vector<std::string> AutoColumns(Criterion criterion) {
  switch (criterion) {
    case Criterion::kEnergyDrop:
    case Criterion::kEnergyRise:
      return {"denergy", "dg4"};
    case Criterion::kPressureDrop:
    case Criterion::kPressureRise:
      return {"dpressure", "dg2_sum"};
    default:
      return {};
  }
}

void LocalCriterion::Check() const {
  const std::string type = "LocalCriterion(" + ToString(criterion) + ")";
  if (column.empty()) ThrowOptionError(type, "column", "\"\"", "a tracks.csv column name");
  if (column == "auto" && AutoColumns(criterion).empty()) {
    ThrowOptionError(type, "column", "\"auto\"",
                     "a tracks.csv column name (\"auto\" is for the energy "
                     "and pressure criteria)");
  }
  if (sign != 1.0 && sign != -1.0) ThrowOptionError(type, "sign", FormatValue(sign), "+1 or -1");
  if (!(scale > 0.0) || !std::isfinite(scale))
    ThrowOptionError(type, "scale", FormatValue(scale), "> 0");
  switch (threshold_mode) {
    case ThresholdMode::kAbsolute:
      if (!(threshold >= 0.0) || !std::isfinite(threshold)) {
        ThrowOptionError(type, "threshold", FormatValue(threshold), "finite and >= 0");
      }
      break;
    case ThresholdMode::kMedian:
      if (!(median_factor > 0.0) || !std::isfinite(median_factor)) {
        ThrowOptionError(type, "median_factor", FormatValue(median_factor), "finite and > 0");
      }
      break;
    case ThresholdMode::kQuantile:
      if (!(quantile >= 0.0 && quantile < 1.0)) {
        ThrowOptionError(type, "quantile", FormatValue(quantile), "in [0, 1)");
      }
      break;
  }
}

ResolvedThreshold ResolveThreshold(const std::vector<double>& values,
                                   const LocalCriterion& criterion) {
  criterion.Check();
  ResolvedThreshold r;
  const double factor = criterion.sign * criterion.scale;
  std::vector<double> v;
  v.reserve(values.size());
  for (double x : values) {
    if (std::isnan(x)) continue;
    v.push_back(criterion.threshold_mode == ThresholdMode::kMedian ? std::fabs(factor * x)
                                                                   : factor * x);
  }
  r.values = v.size();
  if (criterion.threshold_mode == ThresholdMode::kAbsolute) {
    r.threshold = criterion.threshold;
    return r;
  }
  if (v.empty()) {
    r.no_values = true;
    r.threshold = std::numeric_limits<double>::infinity();
    return r;
  }
  if (criterion.threshold_mode == ThresholdMode::kMedian) {
    // The median: the middle value, or the mean of the two middle ones.
    const size_t mid = v.size() / 2;
    std::nth_element(v.begin(), v.begin() + static_cast<long>(mid), v.end());
    double median = v[mid];
    if (v.size() % 2 == 0) {
      median = 0.5 * (median + *std::max_element(v.begin(), v.begin() + static_cast<long>(mid)));
    }
    r.threshold = criterion.median_factor * median;
    return r;
  }
  // The q-quantile, linear between order statistics (h = q (n − 1)), as the global
  // threshold_quantile.
  std::sort(v.begin(), v.end());
  const double h = criterion.quantile * static_cast<double>(v.size() - 1);
  const size_t lo = static_cast<size_t>(std::floor(h));
  const size_t hi = std::min(lo + 1, v.size() - 1);
  r.threshold = v[lo] + (h - static_cast<double>(lo)) * (v[hi] - v[lo]);
  if (r.threshold < 0.0) {
    r.threshold = 0.0;
    r.clamped = true;
  }
  return r;
}

std::string ResolveColumn(const LocalCriterion& criterion, const Table& table) {
  if (criterion.column != "auto") return criterion.column;
  const std::vector<std::string> candidates = AutoColumns(criterion.criterion);
  for (const std::string& c : candidates) {
    if (table.Has(c) && table.HasValues(c)) return c;
  }
  return candidates.back();  // the G² column, even when empty (then nothing is active)
}

LocalCriterion DefaultLocalCriterion(Criterion criterion) {
  LocalCriterion c;
  c.criterion = criterion;
  switch (criterion) {
    case Criterion::kRotation:
      c.column = "dtheta";
      c.scale = 180.0 / kPi;
      c.threshold = 8.0;
      break;
    case Criterion::kDisplacement:
      c.column = "dna_mm";
      c.threshold = 1.2;
      break;
    case Criterion::kEnergyDrop:
      c.column = "dg4";
      c.sign = -1.0;
      c.threshold = 60.0;
      break;
    case Criterion::kEnergyRise:
      c.column = "dg4";
      c.threshold = 60.0;
      break;
    case Criterion::kPressureDrop:
      c.column = "dg2_sum";
      c.sign = -1.0;
      c.threshold = 3.0;
      break;
    case Criterion::kPressureRise:
      c.column = "dg2_sum";
      c.threshold = 3.0;
      break;
  }
  return c;
}

long GrainTracks::RowOf(size_t k, int64_t grain_id) const {
  const auto first = grain.begin() + static_cast<long>(step_begin[k]);
  const auto last = grain.begin() + static_cast<long>(step_begin[k + 1]);
  const auto it = std::lower_bound(first, last, grain_id);
  if (it == last || *it != grain_id) return -1;
  return static_cast<long>(it - grain.begin());
}

GrainTracks LoadGrainTracks(const Table& tracks, const Table& steps) {
  GrainTracks t;
  const std::vector<double>& step = tracks.Column("step");
  const std::vector<double>& grain = tracks.Column("grain_id");
  const size_t n = tracks.rows();
  t.grain.resize(n);
  for (size_t r = 0; r < n; ++r) {
    const int64_t s = IntegerAt(tracks, step, r, "step");
    const int64_t g = IntegerAt(tracks, grain, r, "grain_id");
    if (g < -2147483647 || g > 2147483647) {
      throw std::runtime_error(tracks.Where(r, "grain_id") + ": " + std::to_string(g) +
                               " is outside the 32-bit range grain ids must fit");
    }
    t.grain[r] = static_cast<int32_t>(g);
    if (t.steps.empty() || s != t.steps.back()) {
      if (!t.steps.empty() && s < t.steps.back()) {
        throw std::runtime_error(tracks.Where(r, "step") + ": step " + std::to_string(s) +
                                 " after step " + std::to_string(t.steps.back()) +
                                 ": rows must be in step order, then grain-id order");
      }
      t.steps.push_back(s);
      t.step_begin.push_back(r);
    } else if (g <= t.grain[r - 1]) {
      throw std::runtime_error(tracks.Where(r, "grain_id") + ": grain " + std::to_string(g) +
                               " after grain " + std::to_string(t.grain[r - 1]) + " in step " +
                               std::to_string(s) +
                               ": rows must be in step order, then grain-id order");
    }
  }
  t.step_begin.push_back(n);

  // Strain of each step from steps.csv.
  const std::vector<double>& s_step = steps.Column("step");
  const std::vector<double>& s_strain = steps.Column("strain_accumulated");
  std::vector<std::pair<int64_t, double>> strain_of;
  for (size_t r = 0; r < steps.rows(); ++r) {
    const int64_t s = IntegerAt(steps, s_step, r, "step");
    if (!std::isfinite(s_strain[r])) {
      throw std::runtime_error(steps.Where(r, "strain_accumulated") + ": the value is missing");
    }
    strain_of.emplace_back(s, s_strain[r]);
  }
  std::sort(strain_of.begin(), strain_of.end());
  t.step_strain.resize(t.steps.size());
  for (size_t k = 0; k < t.steps.size(); ++k) {
    const auto it =
        std::lower_bound(strain_of.begin(), strain_of.end(), std::make_pair(t.steps[k], -1e308));
    if (it == strain_of.end() || it->first != t.steps[k]) {
      throw std::runtime_error(tracks.Where(t.step_begin[k], "step") + ": step " +
                               std::to_string(t.steps[k]) + " is not in " + steps.source());
    }
    t.step_strain[k] = it->second;
  }

  // Positions.
  const bool have_mm = tracks.Has("x_mm") && tracks.Has("y_mm");
  const bool have_px = tracks.Has("x") && tracks.Has("y");
  if (have_mm) {
    t.x_mm = tracks.Column("x_mm").data();
    t.y_mm = tracks.Column("y_mm").data();
  } else if (have_px) {
    t.x_mm = tracks.Column("x").data();
    t.y_mm = tracks.Column("y").data();
    t.position_unit = "px";
  } else {
    t.own_nan.assign(n, kNaN);
    t.x_mm = t.y_mm = t.own_nan.data();
    t.position_unit = "none";
  }
  t.x_na_mm = t.x_mm;
  t.y_na_mm = t.y_mm;
  if (tracks.Has("dx_affine") && tracks.Has("dy_affine") && have_px) {
    const std::vector<double>& dx = tracks.Column("dx_affine");
    const std::vector<double>& dy = tracks.Column("dy_affine");
    double bx = 1.0, by = 1.0;
    if (have_mm) {
      bx = FitSlope(tracks.Column("x"), tracks.Column("x_mm"));
      by = FitSlope(tracks.Column("y"), tracks.Column("y_mm"));
    }
    if (bx != 0.0 && by != 0.0) {
      // Σ of each grain's affine displacement so far: a direct table when ids are small.
      int32_t lo = 0, hi = 0;
      for (int32_t g : t.grain) {
        lo = std::min(lo, g);
        hi = std::max(hi, g);
      }
      const bool dense = lo >= 0 && hi < static_cast<int32_t>(4 * n + 1024);
      std::vector<std::pair<double, double>> table(dense ? static_cast<size_t>(hi) + 1 : 0);
      std::unordered_map<int32_t, std::pair<double, double>> map;
      t.own_x_na.resize(n);
      t.own_y_na.resize(n);
      for (size_t r = 0; r < n; ++r) {
        auto& acc = dense ? table[t.grain[r]] : map[t.grain[r]];
        if (!std::isnan(dx[r])) acc.first += dx[r];
        if (!std::isnan(dy[r])) acc.second += dy[r];
        t.own_x_na[r] = t.x_mm[r] - bx * acc.first;
        t.own_y_na[r] = t.y_mm[r] - by * acc.second;
      }
      t.x_na_mm = t.own_x_na.data();
      t.y_na_mm = t.own_y_na.data();
      t.non_affine_corrected = true;
    }
  }
  return t;
}

ContactGraph LoadContacts(const Table& contacts, const GrainTracks& tracks) {
  ContactGraph graph;
  graph.step_begin.assign(tracks.steps.size() + 1, 0);
  const std::vector<double>& step = contacts.Column("step");
  const std::vector<double>& a = contacts.Column("grain_a");
  const std::vector<double>& b = contacts.Column("grain_b");
  std::vector<uint32_t> step_of;  // per kept pair: distinct step index, once out of order
  graph.pairs.reserve(contacts.rows());
  // Grain id -> row at the current step, when ids are small enough for a direct table.
  std::vector<int64_t> lookup;
  size_t lookup_step = static_cast<size_t>(-1);
  size_t k = 0;
  bool in_order = true;
  auto row_of = [&](size_t step_index, int64_t id) -> long {
    if (lookup_step != step_index) {
      std::fill(lookup.begin(), lookup.end(), -1);
      const size_t begin = tracks.step_begin[step_index], end = tracks.step_begin[step_index + 1];
      const int64_t top = end > begin ? tracks.grain[end - 1] : -1;
      if (top >= 0 && top < static_cast<int64_t>(8 * (end - begin) + 1024) &&
          tracks.grain[begin] >= 0) {
        if (static_cast<int64_t>(lookup.size()) <= top) lookup.assign(top + 1, -1);
        for (size_t r = begin; r < end; ++r) lookup[tracks.grain[r]] = static_cast<int64_t>(r);
      }
      lookup_step = step_index;
    }
    if (id >= 0 && id < static_cast<int64_t>(lookup.size()) && lookup[id] >= 0) return lookup[id];
    return tracks.RowOf(step_index, id);
  };
  for (size_t r = 0; r < contacts.rows(); ++r) {
    const int64_t s = IntegerAt(contacts, step, r, "step");
    const int64_t ga = IntegerAt(contacts, a, r, "grain_a");
    const int64_t gb = IntegerAt(contacts, b, r, "grain_b");
    if (gb == -1) continue;  // a wall contact
    if (k >= tracks.steps.size() || tracks.steps[k] != s) {
      const auto it = std::lower_bound(tracks.steps.begin(), tracks.steps.end(), s);
      if (it == tracks.steps.end() || *it != s) {
        throw std::runtime_error(contacts.Where(r, "step") + ": step " + std::to_string(s) +
                                 " has no rows in the tracks table");
      }
      const size_t next = static_cast<size_t>(it - tracks.steps.begin());
      if (next < k && in_order) {  // out of step order: remember every pair's step from here
        in_order = false;
        step_of.reserve(contacts.rows());
        for (size_t kk = 0; kk < graph.step_begin.size() - 1; ++kk) {
          step_of.insert(step_of.end(), graph.step_begin[kk + 1], static_cast<uint32_t>(kk));
        }
      }
      k = next;
    }
    const long ra = row_of(k, ga);
    const long rb = row_of(k, gb);
    if (ra < 0 || rb < 0) {
      throw std::runtime_error(contacts.Where(r, ra < 0 ? "grain_a" : "grain_b") + ": grain " +
                               std::to_string(ra < 0 ? ga : gb) +
                               " is not in the tracks table at step " + std::to_string(s));
    }
    graph.pairs.emplace_back(static_cast<uint32_t>(ra), static_cast<uint32_t>(rb));
    if (!in_order) step_of.push_back(static_cast<uint32_t>(k));
    ++graph.step_begin[k + 1];
  }
  if (!in_order) {  // group the pairs by step (the contract has them in step order already)
    std::vector<size_t> order(graph.pairs.size());
    std::iota(order.begin(), order.end(), 0);
    std::stable_sort(order.begin(), order.end(),
                     [&](size_t x, size_t y) { return step_of[x] < step_of[y]; });
    std::vector<std::pair<uint32_t, uint32_t>> sorted(graph.pairs.size());
    for (size_t i = 0; i < order.size(); ++i) sorted[i] = graph.pairs[order[i]];
    graph.pairs.swap(sorted);
  }
  for (size_t i = 1; i < graph.step_begin.size(); ++i) {
    graph.step_begin[i] += graph.step_begin[i - 1];
  }
  return graph;
}

int LocalAvalancheResult::AvalancheOf(size_t row) const {
  const auto it = std::lower_bound(active_rows.begin(), active_rows.end(), row);
  if (it == active_rows.end() || *it != row) return -1;
  return active_avalanche[it - active_rows.begin()];
}

LocalAvalancheResult DetectLocalAvalanches(const GrainTracks& tracks,
                                           const ContactGraph& contacts,
                                           const std::vector<double>& values,
                                           const LocalCriterion& criterion) {
  criterion.Check();
  const size_t n = tracks.rows();
  if (values.size() != n) {
    throw std::invalid_argument("DetectLocalAvalanches: " + std::to_string(values.size()) +
                                " values for " + std::to_string(n) + " rows");
  }
  if (contacts.step_begin.size() != tracks.steps.size() + 1) {
    throw std::invalid_argument("DetectLocalAvalanches: the contact graph is of another table");
  }
  LocalAvalancheResult result;
  result.criterion = criterion;
  result.threshold = ResolveThreshold(values, criterion);
  const double threshold = result.threshold.threshold;
  const double factor = criterion.sign * criterion.scale;

  // Active rows (ascending) are the union-find's nodes.
  std::vector<uint32_t>& active = result.active_rows;
  std::vector<double> change;
  for (size_t r = 0; r < n; ++r) {
    const double v = factor * values[r];
    if (v > threshold) {  // NaN compares false: a missing value is never active
      active.push_back(static_cast<uint32_t>(r));
      change.push_back(v);
    }
  }
  UnionFind uf(active.size());
  std::vector<uint32_t> step_of(active.size());
  // Per step, row − step_begin → node (or −1), for this step and the previous one.
  size_t widest = 0;
  for (size_t k = 0; k + 1 < tracks.step_begin.size(); ++k) {
    widest = std::max(widest, tracks.step_begin[k + 1] - tracks.step_begin[k]);
  }
  std::vector<int32_t> current(widest, -1), previous(widest, -1);
  size_t i = 0;                                  // next active node
  size_t previous_first = 0, previous_last = 0;  // nodes of the previous step
  for (size_t k = 0; k < tracks.steps.size(); ++k) {
    const size_t begin = tracks.step_begin[k], end = tracks.step_begin[k + 1];
    const size_t first = i;
    for (; i < active.size() && active[i] < end; ++i) {
      step_of[i] = static_cast<uint32_t>(k);
      current[active[i] - begin] = static_cast<int32_t>(i);
    }
    if (i > first) {
      // Clusters: contacts between active grains of this step.
      for (size_t p = contacts.step_begin[k]; p < contacts.step_begin[k + 1]; ++p) {
        const auto [ra, rb] = contacts.pairs[p];
        const int32_t na = current[ra - begin], nb = current[rb - begin];
        if (na >= 0 && nb >= 0) uf.Union(na, nb);
      }
      // Consecutive steps sharing an active grain.
      if (k > 0 && previous_last > previous_first) {
        for (size_t j = first; j < i; ++j) {
          const long prev = tracks.RowOf(k - 1, tracks.grain[active[j]]);
          if (prev < 0) continue;
          const int32_t node = previous[prev - tracks.step_begin[k - 1]];
          if (node >= 0) uf.Union(static_cast<uint32_t>(j), node);
        }
      }
    }
    // Clear the previous step's marks, then this step's become the previous.
    for (size_t j = previous_first; j < previous_last; ++j) {
      previous[active[j] - tracks.step_begin[k - 1]] = -1;
    }
    std::swap(current, previous);
    previous_first = first;
    previous_last = i;
  }

  // Components in order of first appearance (= start step, then first row).
  std::vector<int32_t> component_of_root(active.size(), -1);
  std::vector<int32_t>& avalanche_of_node = result.active_avalanche;
  avalanche_of_node.resize(active.size());
  struct Accumulator {
    size_t first_k = 0, last_k = 0;
    int n_active = 0;
    double total = 0, sx = 0, sy = 0, sxn = 0, syn = 0;
    int n_pos = 0, n_pos_na = 0;
  };
  std::vector<Accumulator> acc;
  for (size_t j = 0; j < active.size(); ++j) {
    const uint32_t root = uf.Find(static_cast<uint32_t>(j));
    if (component_of_root[root] < 0) {
      component_of_root[root] = static_cast<int32_t>(acc.size());
      acc.push_back({});
      acc.back().first_k = step_of[j];
    }
    const int32_t id = component_of_root[root];
    avalanche_of_node[j] = id;
    Accumulator& a = acc[id];
    a.last_k = std::max<size_t>(a.last_k, step_of[j]);
    ++a.n_active;
    a.total += change[j];
    const size_t r = active[j];
    if (!std::isnan(tracks.x_mm[r]) && !std::isnan(tracks.y_mm[r])) {
      a.sx += tracks.x_mm[r];
      a.sy += tracks.y_mm[r];
      ++a.n_pos;
    }
    if (!std::isnan(tracks.x_na_mm[r]) && !std::isnan(tracks.y_na_mm[r])) {
      a.sxn += tracks.x_na_mm[r];
      a.syn += tracks.y_na_mm[r];
      ++a.n_pos_na;
    }
  }
  // Distinct grains per avalanche.
  std::vector<std::pair<int32_t, int32_t>> members(active.size());
  for (size_t j = 0; j < active.size(); ++j) {
    members[j] = {avalanche_of_node[j], tracks.grain[active[j]]};
  }
  std::sort(members.begin(), members.end());
  std::vector<int> n_grains(acc.size(), 0);
  for (size_t j = 0; j < members.size(); ++j) {
    if (j == 0 || members[j] != members[j - 1]) ++n_grains[members[j].first];
  }

  result.avalanches.resize(acc.size());
  for (size_t id = 0; id < acc.size(); ++id) {
    const Accumulator& a = acc[id];
    LocalAvalanche& out = result.avalanches[id];
    out.id = static_cast<int>(id);
    out.start_step = tracks.steps[a.first_k];
    out.end_step = tracks.steps[a.last_k];
    out.start_strain = tracks.step_strain[a.first_k > 0 ? a.first_k - 1 : 0];
    out.end_strain = tracks.step_strain[a.last_k];
    out.duration = out.end_strain - out.start_strain;
    out.n_steps = static_cast<int>(a.last_k - a.first_k + 1);
    out.n_grains = n_grains[id];
    out.n_active = a.n_active;
    out.total_change = a.total;
    out.x_mm = a.n_pos ? a.sx / a.n_pos : kNaN;
    out.y_mm = a.n_pos ? a.sy / a.n_pos : kNaN;
    out.x_na_mm = a.n_pos_na ? a.sxn / a.n_pos_na : kNaN;
    out.y_na_mm = a.n_pos_na ? a.syn / a.n_pos_na : kNaN;
  }
  return result;
}

std::vector<int> CountLocalInGlobal(const std::vector<GlobalAvalanche>& global,
                                    const std::vector<LocalAvalanche>& local) {
  // Local avalanches sorted by start strain (their id order already is).
  std::vector<double> start(local.size());
  double longest = 0.0;
  for (size_t i = 0; i < local.size(); ++i) {
    start[i] = local[i].start_strain;
    longest = std::max(longest, local[i].duration);
  }
  std::vector<size_t> order(local.size());
  std::iota(order.begin(), order.end(), 0);
  std::stable_sort(order.begin(), order.end(),
                   [&](size_t a, size_t b) { return start[a] < start[b]; });
  std::vector<double> sorted_start(local.size());
  for (size_t i = 0; i < order.size(); ++i) sorted_start[i] = start[order[i]];
  std::vector<int> counts(global.size(), 0);
  for (size_t g = 0; g < global.size(); ++g) {
    const double sb = global[g].start_strain, se = global[g].end_strain;
    auto it = std::lower_bound(sorted_start.begin(), sorted_start.end(), sb - longest);
    for (size_t i = static_cast<size_t>(it - sorted_start.begin());
         i < sorted_start.size() && sorted_start[i] < se; ++i) {
      const LocalAvalanche& l = local[order[i]];
      if (std::min(l.end_strain, se) - std::max(l.start_strain, sb) > 0.0) ++counts[g];
    }
  }
  return counts;
}

std::vector<bool> Overlaps(const LocalAvalancheResult& a, const LocalAvalancheResult& b) {
  std::vector<bool> flags(a.avalanches.size(), false);
  size_t j = 0;
  for (size_t i = 0; i < a.active_rows.size(); ++i) {
    while (j < b.active_rows.size() && b.active_rows[j] < a.active_rows[i]) ++j;
    if (j < b.active_rows.size() && b.active_rows[j] == a.active_rows[i]) {
      flags[a.active_avalanche[i]] = true;
    }
  }
  return flags;
}

std::vector<OverlapClass> OverlapRatioBySize(const std::vector<LocalAvalanche>& avalanches,
                                             const std::vector<std::vector<bool>>& flags) {
  std::vector<OverlapClass> classes;
  std::vector<std::vector<int>> hits;
  for (size_t i = 0; i < avalanches.size(); ++i) {
    const int n = std::max(avalanches[i].n_grains, 1);
    int c = 0;
    while ((1 << c) < n) ++c;  // class c holds N in [2^(c-1) + 1, 2^c]; class 0 is N = 1
    while (static_cast<int>(classes.size()) <= c) {
      const int cc = static_cast<int>(classes.size());
      OverlapClass oc;
      oc.n_lo = cc == 0 ? 1 : (1 << (cc - 1)) + 1;
      oc.n_hi = 1 << cc;
      classes.push_back(oc);
      hits.emplace_back(flags.size(), 0);
    }
    ++classes[c].count;
    for (size_t f = 0; f < flags.size(); ++f) hits[c][f] += flags[f][i] ? 1 : 0;
  }
  std::vector<OverlapClass> out;
  for (size_t c = 0; c < classes.size(); ++c) {
    if (classes[c].count == 0) continue;
    for (size_t f = 0; f < flags.size(); ++f) {
      classes[c].ratio.push_back(static_cast<double>(hits[c][f]) / classes[c].count);
    }
    out.push_back(classes[c]);
  }
  return out;
}

}  // namespace fringe
