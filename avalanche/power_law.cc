#include "avalanche/power_law.h"

#include <algorithm>
#include <array>
#include <cmath>
#include <cstring>
#include <functional>
#include <limits>
#include <numeric>
#include <random>
#include <stdexcept>
#include <thread>

#include "util/option_util.h"

namespace fringe {
namespace {

constexpr double kNaN = std::numeric_limits<double>::quiet_NaN();
constexpr double kInf = std::numeric_limits<double>::infinity();
constexpr double kPi = 3.14159265358979323846;

// ---------------------------------------------------------------------------------------------
// Parallel loops with per-item generators: results do not depend on the thread count.

uint64_t SplitMix64(uint64_t x) {
  x += 0x9e3779b97f4a7c15ull;
  x = (x ^ (x >> 30)) * 0xbf58476d1ce4e5b9ull;
  x = (x ^ (x >> 27)) * 0x94d049bb133111ebull;
  return x ^ (x >> 31);
}

uint64_t ItemSeed(uint64_t seed, uint64_t stream, uint64_t item) {
  return SplitMix64(SplitMix64(SplitMix64(seed) ^ stream) ^ item);
}

int ThreadCount(int threads, int count) {
  if (threads <= 0) threads = static_cast<int>(std::max(1u, std::thread::hardware_concurrency()));
  return std::max(1, std::min(threads, count));
}

// body(item, thread) for item in [0, count), thread in [0, ThreadCount(threads, count)).
void ParallelFor(int count, int threads, const std::function<void(int, int)>& body) {
  threads = ThreadCount(threads, count);
  if (threads <= 1) {
    for (int i = 0; i < count; ++i) body(i, 0);
    return;
  }
  std::vector<std::thread> pool;
  for (int t = 0; t < threads; ++t) {
    pool.emplace_back([&, t] {
      for (int i = t; i < count; i += threads) body(i, t);
    });
  }
  for (std::thread& th : pool) th.join();
}

// ---------------------------------------------------------------------------------------------
// Special functions.

// log(erfc(z)) without underflow for large z.
double LogErfc(double z) {
  if (z < 20.0) return std::log(std::erfc(z));
  const double z2 = z * z;
  return -z2 - std::log(z * std::sqrt(kPi)) + std::log1p(-0.5 / z2 + 0.75 / (z2 * z2));
}

// log(Σ exp(v)) of a list.
double LogSumExp(const std::vector<double>& v) {
  double m = -kInf;
  for (double x : v) m = std::max(m, x);
  if (!std::isfinite(m)) return m;
  double s = 0.0;
  for (double x : v) s += std::exp(x - m);
  return m + std::log(s);
}

// log ∫_c^∞ exp(f(ln x)) dx for a log-density in u = ln x that rises at most once and then falls
// (f(u) = −α u − λ e^u + ...): Simpson's rule in u = ln x over the range where it matters.
double LogIntegralFromLog(double c, const std::function<double(double)>& log_f) {
  // g(u) = log_f(u) + u is the integrand's log in u (dx = x du).
  auto g = [&](double u) { return log_f(u) + u; };
  const double u0 = std::log(c);
  // Find the maximum and where g has fallen 50 below it, stepping 0.25 in u.
  double gmax = g(u0), u = u0, step = 0.25;
  double umax_g = u0;
  double hi = u0;
  for (int i = 0; i < 20000; ++i) {
    hi = u + step;
    const double gv = g(hi);
    if (gv > gmax) {
      gmax = gv;
      umax_g = hi;
    }
    if (gv < gmax - 50.0 && hi > umax_g) break;
    u = hi;
    if (i > 400) step *= 1.05;  // slowly decaying tails: widen
  }
  const int intervals = 2000;
  const double h = (hi - u0) / intervals;
  double s = 0.0;
  for (int i = 0; i <= intervals; ++i) {
    const double w = (i == 0 || i == intervals) ? 1.0 : (i % 2 ? 4.0 : 2.0);
    s += w * std::exp(g(u0 + i * h) - gmax);
  }
  return gmax + std::log(s * h / 3.0);
}

// Nelder–Mead minimisation in two dimensions.
std::array<double, 2> Minimize2(const std::function<double(const std::array<double, 2>&)>& f,
                                std::array<double, 2> start,
                                std::array<double, 2> step,
                                double* fmin) {
  std::array<std::array<double, 2>, 3> p = {
      start, {start[0] + step[0], start[1]}, {start[0], start[1] + step[1]}};
  std::array<double, 3> v;
  auto eval = [&](const std::array<double, 2>& x) {
    const double y = f(x);
    return std::isfinite(y) ? y : kInf;
  };
  for (int i = 0; i < 3; ++i) v[i] = eval(p[i]);
  for (int iter = 0; iter < 2000; ++iter) {
    std::array<int, 3> o = {0, 1, 2};
    std::sort(o.begin(), o.end(), [&](int a, int b) { return v[a] < v[b]; });
    const int best = o[0], mid = o[1], worst = o[2];
    if (std::fabs(v[worst] - v[best]) <= 1e-12 * (1.0 + std::fabs(v[best])) && iter > 20) break;
    const std::array<double, 2> c = {0.5 * (p[best][0] + p[mid][0]),
                                     0.5 * (p[best][1] + p[mid][1])};
    auto along = [&](double t) {
      return std::array<double, 2>{c[0] + t * (p[worst][0] - c[0]),
                                   c[1] + t * (p[worst][1] - c[1])};
    };
    const auto r = along(-1.0);
    const double vr = eval(r);
    if (vr < v[best]) {
      const auto e = along(-2.0);
      const double ve = eval(e);
      if (ve < vr) {
        p[worst] = e;
        v[worst] = ve;
      } else {
        p[worst] = r;
        v[worst] = vr;
      }
    } else if (vr < v[mid]) {
      p[worst] = r;
      v[worst] = vr;
    } else {
      const auto k = vr < v[worst] ? along(-0.5) : along(0.5);
      const double vk = eval(k);
      if (vk < std::min(vr, v[worst])) {
        p[worst] = k;
        v[worst] = vk;
      } else {
        for (int i : {mid, worst}) {
          p[i] = {0.5 * (p[i][0] + p[best][0]), 0.5 * (p[i][1] + p[best][1])};
          v[i] = eval(p[i]);
        }
      }
    }
  }
  int best = 0;
  for (int i = 1; i < 3; ++i) {
    if (v[i] < v[best]) best = i;
  }
  *fmin = v[best];
  return p[best];
}

// ---------------------------------------------------------------------------------------------
// The data, sorted, with what every x_min candidate needs.

struct Sorted {
  std::vector<double> x;       // ascending, > 0
  std::vector<double> log_x;   // ln x
  std::vector<double> suffix;  // suffix[i] = Σ_{j >= i} ln x_j (size n + 1)

  explicit Sorted(std::vector<double> values) : x(std::move(values)) {
    std::sort(x.begin(), x.end());
    Index();
  }
  Sorted() = default;
  void Index() {
    log_x.resize(x.size());
    for (size_t i = 0; i < x.size(); ++i) log_x[i] = std::log(x[i]);
    suffix.assign(x.size() + 1, 0.0);
    for (size_t i = x.size(); i-- > 0;) suffix[i] = suffix[i + 1] + log_x[i];
  }
  size_t n() const { return x.size(); }
  // First index with x >= v.
  size_t Lower(double v) const {
    return static_cast<size_t>(std::lower_bound(x.begin(), x.end(), v) - x.begin());
  }
};

struct TailFit {
  bool ok = false;
  size_t start = 0;  // first index of the tail
  double xmin = kNaN;
  double alpha = kNaN;
  double ks = kInf;
};

// Solves d ln ζ(α, q)/dα = −mean_log for α (ln ζ is convex in α, so its derivative increases
// from −∞ at α → 1 towards −ln q): bisection-safeguarded Newton.
double SolveDiscreteAlpha(double q, double mean_log, double start) {
  if (!(mean_log > std::log(q))) return kNaN;
  double lo = 1.0 + 1e-10, hi = std::max(start, 1.5);
  double z, d1, d2;
  auto slope = [&](double a) {
    HurwitzZetaDerivatives(a, q, &z, &d1, &d2);
    return d1 / z + mean_log;  // increasing in a; root wanted
  };
  for (int i = 0; i < 60 && slope(hi) < 0.0; ++i) {
    lo = hi;
    hi = 1.0 + 2.0 * (hi - 1.0);
  }
  double a = std::clamp(start, lo, hi);
  for (int iter = 0; iter < 100; ++iter) {
    HurwitzZetaDerivatives(a, q, &z, &d1, &d2);
    const double g = d1 / z + mean_log;
    const double gp = d2 / z - (d1 / z) * (d1 / z);
    if (g < 0.0) {
      lo = a;
    } else {
      hi = a;
    }
    double next = gp > 0.0 ? a - g / gp : kNaN;
    if (!(next > lo && next < hi)) next = 0.5 * (lo + hi);
    if (std::fabs(next - a) < 1e-12 * a || hi - lo < 1e-12) return next;
    a = next;
  }
  return a;
}

// exp(y) for y <= 0 (clamped at −700), by range reduction y = k ln 2 + r, |r| <= ln2/2, and a
// degree-13 Taylor polynomial (relative error < 2e-16): a loop of these vectorises, unlike
// calls to std::exp, and the KS scan below is where the statistics spend their time.
inline double ExpNonPositive(double y) {
  y = std::max(y, -700.0);
  const double k = std::nearbyint(y * 1.4426950408889634);
  const double r = (y - k * 0.6931471805599453) - k * 2.3190468138462996e-17;
  double p = 1.0 / 6227020800.0;
  for (double c :
       {1.0 / 479001600.0, 1.0 / 39916800.0, 1.0 / 3628800.0, 1.0 / 362880.0, 1.0 / 40320.0,
        1.0 / 5040.0, 1.0 / 720.0, 1.0 / 120.0, 1.0 / 24.0, 1.0 / 6.0, 0.5, 1.0, 1.0}) {
    p = p * r + c;
  }
  const int64_t bits = (static_cast<int64_t>(k) + 1023) << 52;
  double scale;
  std::memcpy(&scale, &bits, sizeof(scale));
  return p * scale;
}

// KS distance of the continuous power law (xmin = x[start], alpha) to the tail. `cdf` is
// scratch.
double ContinuousKs(const Sorted& s, size_t start, double alpha, std::vector<double>* cdf) {
  const size_t m = s.n() - start;
  const double lx0 = s.log_x[start];
  const double beta = alpha - 1.0;
  cdf->resize(m);
  double* f = cdf->data();
  const double* lx = s.log_x.data() + start;
  for (size_t j = 0; j < m; ++j) f[j] = 1.0 - ExpNonPositive(-beta * (lx[j] - lx0));
  double d = 0.0;
  const double inv_m = 1.0 / static_cast<double>(m);
  for (size_t j = 0; j < m; ++j) {
    const double lo = static_cast<double>(j) * inv_m;
    d = std::max(d, std::max(std::fabs(f[j] - lo), std::fabs(f[j] - lo - inv_m)));
  }
  return d;
}

// KS distance of the discrete power law to the tail, over every integer of the tail's range:
// at each distinct value u, |S(u) − F(u)| and |S(u⁻) − F(u − 1)|.
double DiscreteKs(const Sorted& s, size_t start, double alpha) {
  const size_t m = s.n() - start;
  const double q = s.x[start];
  const double z0 = HurwitzZeta(alpha, q);
  double d = 0.0;
  double zeta_at = z0;  // ζ(α, u) for the current u, stepped or recomputed
  double u = q;
  size_t j = start;
  double below = 0.0;  // S just below u
  while (j < s.n()) {
    const double value = s.x[j];
    if (value - u > 64.0) {
      zeta_at = HurwitzZeta(alpha, value);
    } else {
      for (double k = u; k < value; k += 1.0) zeta_at -= std::pow(k, -alpha);
    }
    u = value;
    size_t j2 = j;
    while (j2 < s.n() && s.x[j2] == value) ++j2;
    const double f_before = 1.0 - zeta_at / z0;  // F(u − 1)
    const double s_at = static_cast<double>(j2 - start) / m;
    const double zeta_next = zeta_at - std::pow(u, -alpha);
    const double f_at = 1.0 - zeta_next / z0;  // F(u)
    d = std::max(d, std::max(std::fabs(below - f_before), std::fabs(s_at - f_at)));
    below = s_at;
    zeta_at = zeta_next;
    u += 1.0;
    j = j2;
  }
  return d;
}

TailFit FitTail(const Sorted& s, size_t start, bool discrete, bool need_ks = true) {
  TailFit fit;
  const size_t m = s.n() - start;
  if (m < 2) return fit;
  const double xmin = s.x[start];
  const double sum_log = s.suffix[start];
  const double excess = sum_log - static_cast<double>(m) * std::log(xmin);
  if (!(excess > 1e-12 * static_cast<double>(m))) return fit;  // all equal to xmin
  double alpha;
  if (discrete) {
    const double approx =
        1.0 + static_cast<double>(m) / (sum_log - static_cast<double>(m) * std::log(xmin - 0.5));
    alpha = SolveDiscreteAlpha(xmin, sum_log / static_cast<double>(m),
                               std::isfinite(approx) && approx > 1.0 ? approx : 2.0);
  } else {
    alpha = 1.0 + static_cast<double>(m) / excess;
  }
  if (!std::isfinite(alpha)) return fit;
  fit.ok = true;
  fit.start = start;
  fit.xmin = xmin;
  fit.alpha = alpha;
  if (need_ks) {
    thread_local std::vector<double> cdf;
    fit.ks = discrete ? DiscreteKs(s, start, alpha) : ContinuousKs(s, start, alpha, &cdf);
  }
  return fit;
}

// Candidate tail starts: first indices of distinct values leaving >= min_tail points, the
// largest value excluded, thinned to `count` log-spaced ones.
std::vector<size_t> Candidates(const Sorted& s, int min_tail, int count) {
  std::vector<size_t> starts;
  for (size_t i = 0; i < s.n(); ++i) {
    if (i > 0 && s.x[i] == s.x[i - 1]) continue;
    if (s.n() - i < static_cast<size_t>(min_tail)) break;
    if (s.x[i] == s.x.back()) break;
    starts.push_back(i);
  }
  if (count <= 0 || starts.size() <= static_cast<size_t>(count)) return starts;
  std::vector<size_t> thinned;
  const double l0 = s.log_x[starts.front()], l1 = s.log_x[starts.back()];
  size_t k = 0;
  for (int c = 0; c < count; ++c) {
    const double target = l0 + (l1 - l0) * c / (count - 1);
    while (k + 1 < starts.size() && s.log_x[starts[k]] < target) ++k;
    if (thinned.empty() || thinned.back() != starts[k]) thinned.push_back(starts[k]);
  }
  return thinned;
}

// The best tail fit (smallest KS), or a fixed x_min. flag gets the reason when none.
TailFit Scan(const Sorted& s,
             bool discrete,
             const PowerLawOptions& o,
             std::string* flag,
             bool need_ks = true) {
  TailFit best;
  if (o.fixed_xmin > 0.0) {
    const size_t start = s.Lower(o.fixed_xmin);
    if (s.n() - start < static_cast<size_t>(o.min_tail)) {
      *flag = "too_few_tail_points";
      return best;
    }
    best = FitTail(s, start, discrete, need_ks);
    if (best.ok) best.xmin = o.fixed_xmin;
    if (!best.ok) *flag = "xmin_at_max";
    return best;
  }
  for (size_t start : Candidates(s, o.min_tail, o.xmin_candidates)) {
    const TailFit f = FitTail(s, start, discrete);
    if (f.ok && f.ks < best.ks) best = f;
  }
  if (!best.ok) *flag = "xmin_at_max";
  return best;
}

// Sorted resample with replacement of a sorted vector (counts, then in order). `counts` is
// scratch; buffers are reused across calls (fresh pages cost more than the resample here).
void Resample(const std::vector<double>& sorted,
              std::mt19937_64& rng,
              std::vector<uint32_t>* counts,
              std::vector<double>* out) {
  const size_t n = sorted.size();
  counts->assign(n, 0);
  std::uniform_int_distribution<size_t> pick(0, n - 1);
  for (size_t i = 0; i < n; ++i) ++(*counts)[pick(rng)];
  out->clear();
  for (size_t i = 0; i < n; ++i) out->insert(out->end(), (*counts)[i], sorted[i]);
}

// Draws from the fitted power law above xmin.
class PowerLawSampler {
 public:
  PowerLawSampler(double xmin, double alpha, bool discrete)
      : xmin_(xmin), alpha_(alpha), discrete_(discrete) {
    if (!discrete) return;
    // Survival table P(X >= xmin + k) for k < kTable, stepped from ζ(α, xmin).
    const double z0 = HurwitzZeta(alpha, xmin);
    double z = z0;
    survival_.reserve(kTable + 1);
    for (int k = 0; k <= kTable; ++k) {
      survival_.push_back(z / z0);
      z -= std::pow(xmin + k, -alpha);
    }
  }
  double operator()(std::mt19937_64& rng) const {
    std::uniform_real_distribution<double> uniform(0.0, 1.0);
    return FromSurvival(1.0 - uniform(rng));  // (0, 1]
  }
  // The value whose survival probability is u in (0, 1]; non-increasing in u.
  double FromSurvival(double u) const {
    if (!discrete_) return xmin_ * std::pow(u, -1.0 / (alpha_ - 1.0));
    if (u > survival_.back()) {
      // Largest k with survival_[k] >= u: X = xmin + k.
      const auto it = std::upper_bound(survival_.begin(), survival_.end(), u,
                                       [](double a, double b) { return a > b; });
      return xmin_ + static_cast<double>(it - survival_.begin() - 1);
    }
    // Far tail: the continuous approximation beyond the table (relative error ~1/kTable²).
    const double x0 = xmin_ + kTable - 0.5;
    const double x = std::floor(x0 * std::pow(u / survival_.back(), -1.0 / (alpha_ - 1.0)) + 0.5);
    return std::min(x, 1e15);
  }
  // m values in ascending order without sorting: sorted uniforms from exponential spacings.
  void SortedSample(size_t m, std::mt19937_64& rng, std::vector<double>* out) const {
    std::exponential_distribution<double> exponential(1.0);
    const size_t start = out->size();
    out->resize(start + m);
    double total = 0.0;
    for (size_t i = 0; i < m; ++i) {
      total += exponential(rng);
      (*out)[start + i] = total;
    }
    total += exponential(rng);
    // u_i = 1 − S_i / S_{m+1} decreases, so the values increase.
    for (size_t i = 0; i < m; ++i) {
      (*out)[start + i] = FromSurvival(std::max(1.0 - (*out)[start + i] / total, 1e-300));
    }
  }

 private:
  static constexpr int kTable = 10000;
  double xmin_, alpha_;
  bool discrete_;
  std::vector<double> survival_;
};

// ---------------------------------------------------------------------------------------------
// Likelihood-ratio tests on the tail.

double LogPowerLaw(double x, double xmin, double alpha, bool discrete, double log_zeta) {
  if (discrete) return -alpha * std::log(x) - log_zeta;
  return std::log(alpha - 1.0) - std::log(xmin) - alpha * std::log(x / xmin);
}

// Log-normaliser of a discrete density exp(log_f(k)) over k >= xmin: exact sum of the first
// kTerms integers, then the integral from xmin + kTerms − 1/2 (midpoint rule).
double LogDiscreteNorm(double xmin,
                       const std::function<double(double)>& log_f,
                       const std::function<double(double)>& log_tail_integral) {
  constexpr int kTerms = 200;
  std::vector<double> terms;
  terms.reserve(kTerms + 1);
  for (int k = 0; k < kTerms; ++k) terms.push_back(log_f(xmin + k));
  terms.push_back(log_tail_integral(xmin + kTerms - 0.5));
  return LogSumExp(terms);
}

PowerLawComparison Vuong(const std::string& name,
                         const std::vector<double>& ratios,
                         bool nested,
                         std::vector<std::string> parameter_names,
                         std::vector<double> parameters) {
  PowerLawComparison c;
  c.alternative = name;
  c.nested = nested;
  c.parameter_names = std::move(parameter_names);
  c.parameters = std::move(parameters);
  const double n = static_cast<double>(ratios.size());
  double sum = 0.0;
  for (double r : ratios) sum += r;
  const double mean = sum / n;
  double var = 0.0;
  for (double r : ratios) var += (r - mean) * (r - mean);
  var /= n;
  c.log_likelihood_ratio = sum;
  if (!std::isfinite(sum)) {
    c.flags.push_back("fit_failed");
    return c;
  }
  if (nested) c.p_nested = std::erfc(std::sqrt(std::fabs(sum)));
  if (!(var > 0.0)) {
    c.flags.push_back("zero_variance");
    c.normalized_ratio = kNaN;
    c.p = kNaN;
    c.ok = nested;
    return c;
  }
  c.normalized_ratio = sum / std::sqrt(var * n);
  c.p = std::erfc(std::fabs(c.normalized_ratio) / std::sqrt(2.0));
  c.ok = true;
  return c;
}

std::vector<PowerLawComparison> Compare(const std::vector<double>& tail,
                                        double xmin,
                                        double alpha,
                                        bool discrete) {
  const size_t m = tail.size();
  const double log_zeta = discrete ? std::log(HurwitzZeta(alpha, xmin)) : 0.0;
  std::vector<double> lpl(m);
  double mean_x = 0.0, mean_log = 0.0;
  for (size_t i = 0; i < m; ++i) {
    lpl[i] = LogPowerLaw(tail[i], xmin, alpha, discrete, log_zeta);
    mean_x += tail[i];
    mean_log += std::log(tail[i]);
  }
  mean_x /= m;
  mean_log /= m;
  std::vector<PowerLawComparison> out;
  std::vector<double> ratio(m);

  // Exponential.
  {
    const double excess = mean_x - xmin;
    const double lambda = discrete ? std::log1p(1.0 / excess) : 1.0 / excess;
    for (size_t i = 0; i < m; ++i) {
      const double le = discrete ? std::log(-std::expm1(-lambda)) - lambda * (tail[i] - xmin)
                                 : std::log(lambda) - lambda * (tail[i] - xmin);
      ratio[i] = lpl[i] - le;
    }
    out.push_back(Vuong("exponential", ratio, false, {"lambda"}, {lambda}));
  }

  // Lognormal, truncated to x >= xmin.
  {
    double var_log = 0.0;
    for (double x : tail) var_log += (std::log(x) - mean_log) * (std::log(x) - mean_log);
    var_log = std::max(var_log / m, 1e-6);
    auto log_norm = [&](double mu, double sigma) {
      if (!discrete) {
        return std::log(0.5) + LogErfc((std::log(xmin) - mu) / (sigma * std::sqrt(2.0)));
      }
      auto log_f = [&](double k) {
        const double l = std::log(k);
        return -l - (l - mu) * (l - mu) / (2 * sigma * sigma);
      };
      auto tail_int = [&](double c) {
        return std::log(sigma * std::sqrt(2 * kPi) * 0.5) +
               LogErfc((std::log(c) - mu) / (sigma * std::sqrt(2.0)));
      };
      return LogDiscreteNorm(xmin, log_f, tail_int);
    };
    auto nll = [&](const std::array<double, 2>& p) {
      const double mu = p[0], sigma = std::exp(p[1]);
      const double ln = log_norm(mu, sigma);
      double s = 0.0;
      for (double x : tail) {
        const double l = std::log(x);
        double lp = -l - (l - mu) * (l - mu) / (2 * sigma * sigma) - ln;
        if (!discrete) lp -= std::log(sigma) + 0.5 * std::log(2 * kPi);
        s -= lp;
      }
      return s;
    };
    double f = 0;
    auto p = Minimize2(nll, {mean_log, 0.5 * std::log(var_log)}, {0.5, 0.3}, &f);
    p = Minimize2(nll, p, {0.1, 0.1}, &f);
    const double mu = p[0], sigma = std::exp(p[1]);
    const double ln = log_norm(mu, sigma);
    for (size_t i = 0; i < m; ++i) {
      const double l = std::log(tail[i]);
      double lp = -l - (l - mu) * (l - mu) / (2 * sigma * sigma) - ln;
      if (!discrete) lp -= std::log(sigma) + 0.5 * std::log(2 * kPi);
      ratio[i] = lpl[i] - lp;
    }
    out.push_back(Vuong("lognormal", ratio, false, {"mu", "sigma"}, {mu, sigma}));
  }

  // Power law with exponential cut-off: p(x) ∝ x^−a e^−λx, x >= xmin.
  {
    auto log_norm = [&](double a, double lambda) {
      auto log_f_u = [&](double u) { return -a * u - lambda * std::exp(u); };
      if (!discrete) return LogIntegralFromLog(xmin, log_f_u);
      auto log_f = [&](double k) { return -a * std::log(k) - lambda * k; };
      auto tail_int = [&](double c) { return LogIntegralFromLog(c, log_f_u); };
      return LogDiscreteNorm(xmin, log_f, tail_int);
    };
    auto nll = [&](const std::array<double, 2>& p) {
      const double a = p[0], lambda = std::exp(p[1]);
      const double ln = log_norm(a, lambda);
      double s = 0.0;
      for (double x : tail) s += a * std::log(x) + lambda * x;
      return s + static_cast<double>(m) * ln;
    };
    double f = 0;
    auto p = Minimize2(nll, {alpha, std::log(0.1 / mean_x)}, {0.2, 1.0}, &f);
    p = Minimize2(nll, p, {0.05, 0.3}, &f);
    const double a = p[0], lambda = std::exp(p[1]);
    const double ln = log_norm(a, lambda);
    for (size_t i = 0; i < m; ++i) {
      ratio[i] = lpl[i] - (-a * std::log(tail[i]) - lambda * tail[i] - ln);
    }
    out.push_back(Vuong("truncated_power_law", ratio, true, {"alpha", "lambda"}, {a, lambda}));
  }
  return out;
}

}  // namespace

// -----------------------------------------------------------------------------------------------

void PowerLawOptions::Check() const {
  const char* type = "PowerLawOptions";
  if (min_tail < 2 || min_tail > 1000000000)
    ThrowOptionError(type, "min_tail", FormatValue(min_tail), "in [2, 1e9]");
  if (xmin_candidates < 0)
    ThrowOptionError(type, "xmin_candidates", FormatValue(xmin_candidates), ">= 0");
  if (!(fixed_xmin >= 0.0) || !std::isfinite(fixed_xmin)) {
    ThrowOptionError(type, "fixed_xmin", FormatValue(fixed_xmin), "finite and >= 0 (0: search)");
  }
  if (bootstrap < 0 || bootstrap > 1000000)
    ThrowOptionError(type, "bootstrap", FormatValue(bootstrap), "in [0, 1e6]");
  if (gof_resamples < 0 || gof_resamples > 1000000) {
    ThrowOptionError(type, "gof_resamples", FormatValue(gof_resamples), "in [0, 1e6]");
  }
  if (threads < 0 || threads > 1024)
    ThrowOptionError(type, "threads", FormatValue(threads), "in [0, 1024]");
}

double HurwitzZeta(double s, double q) {
  double z, d1, d2;
  HurwitzZetaDerivatives(s, q, &z, &d1, &d2);
  return z;
}

void HurwitzZetaDerivatives(double s, double q, double* zeta, double* d1, double* d2) {
  // Euler–Maclaurin: Σ_{k<N} (q+k)^−s + a^{1−s}/(s−1) + a^−s/2
  //                  + Σ_j B_2j/(2j)! (s)_{2j−1} a^{−s−2j+1},  a = q + N.
  static constexpr double kB2j[] = {1.0 / 6,  -1.0 / 30,     1.0 / 42, -1.0 / 30,
                                    5.0 / 66, -691.0 / 2730, 7.0 / 6,  -3617.0 / 510};
  const int N = 12 + static_cast<int>(std::ceil(std::min(s, 60.0)));
  double z = 0, z1 = 0, z2 = 0;
  for (int k = 0; k < N; ++k) {
    const double l = std::log(q + k);
    const double t = std::exp(-s * l);
    z += t;
    z1 -= l * t;
    z2 += l * l * t;
  }
  const double a = q + N, L = std::log(a);
  {
    const double f = std::exp((1 - s) * L) / (s - 1);
    const double u = L + 1 / (s - 1);
    z += f;
    z1 -= f * u;
    z2 += f * (u * u + 1 / ((s - 1) * (s - 1)));
  }
  {
    const double f = 0.5 * std::exp(-s * L);
    z += f;
    z1 -= L * f;
    z2 += L * L * f;
  }
  double factorial = 1.0;  // (2j)!
  // (s)_{2j−1} = s (s+1) ... (s+2j−2) in logs, with Σ 1/(s+i) and −Σ 1/(s+i)², grown by two
  // factors per j.
  double log_rising = std::log(s), u_sum = 1 / s, w_sum = -1 / (s * s);
  for (int j = 1; j <= 8; ++j) {
    factorial *= (2.0 * j - 1) * (2.0 * j);
    if (j > 1) {
      for (double f : {s + 2 * j - 3, s + 2 * j - 2}) {
        log_rising += std::log(f);
        u_sum += 1 / f;
        w_sum -= 1 / (f * f);
      }
    }
    const double u = u_sum - L;
    const double t = kB2j[j - 1] / factorial * std::exp(log_rising - (s + 2 * j - 1) * L);
    z += t;
    z1 += t * u;
    z2 += t * (u * u + w_sum);
  }
  *zeta = z;
  *d1 = z1;
  *d2 = z2;
}

double DiscreteExponent(const std::vector<double>& values, double xmin) {
  double n = 0, sum_log = 0;
  for (double v : values) {
    if (v >= xmin) {
      n += 1;
      sum_log += std::log(v);
    }
  }
  if (n < 2) return kNaN;
  return SolveDiscreteAlpha(xmin, sum_log / n, 2.0);
}

double ContinuousExponent(const std::vector<double>& values, double xmin) {
  double n = 0, excess = 0;
  for (double v : values) {
    if (v >= xmin) {
      n += 1;
      excess += std::log(v / xmin);
    }
  }
  if (n < 2 || !(excess > 0)) return kNaN;
  return 1.0 + n / excess;
}

PowerLawFit FitPowerLaw(const std::vector<double>& values,
                        bool discrete,
                        const PowerLawOptions& options) {
  options.Check();
  PowerLawFit fit;
  fit.discrete = discrete;
  fit.xmin = fit.exponent = fit.exponent_se = fit.ci95_lo = fit.ci95_hi = kNaN;
  fit.ks_distance = fit.gof_p = kNaN;
  std::vector<double> kept;
  kept.reserve(values.size());
  for (double v : values) {
    if (std::isfinite(v) && v > 0.0) {
      if (discrete && (v != std::floor(v))) {
        throw std::invalid_argument("FitPowerLaw: discrete value " + FormatValue(v) +
                                    " is not an integer");
      }
      kept.push_back(v);
    } else {
      ++fit.n_dropped;
    }
  }
  fit.n = kept.size();
  if (kept.empty()) {
    fit.flags.push_back("no_data");
    return fit;
  }
  const Sorted s(std::move(kept));
  if (s.x.front() == s.x.back()) fit.flags.push_back("all_equal");
  if (s.n() < static_cast<size_t>(options.min_tail)) fit.flags.push_back("too_few_points");
  if (!fit.flags.empty()) return fit;
  std::string flag;
  const TailFit best = Scan(s, discrete, options, &flag);
  if (!best.ok) {
    fit.flags.push_back(flag);
    return fit;
  }
  fit.ok = true;
  fit.xmin = best.xmin;
  fit.exponent = best.alpha;
  fit.n_tail = s.n() - best.start;
  fit.ks_distance = best.ks;
  const double m = static_cast<double>(fit.n_tail);
  if (discrete) {
    double z, d1, d2;
    HurwitzZetaDerivatives(best.alpha, best.xmin, &z, &d1, &d2);
    const double curvature = d2 / z - (d1 / z) * (d1 / z);
    fit.exponent_se = curvature > 0 ? 1.0 / std::sqrt(m * curvature) : kNaN;
  } else {
    fit.exponent_se = (best.alpha - 1.0) / std::sqrt(m);
  }

  // Bootstrap interval.
  if (options.bootstrap > 0) {
    PowerLawOptions inner = options;
    if (!options.bootstrap_xmin) inner.fixed_xmin = best.xmin;
    std::vector<double> alphas(options.bootstrap, kNaN);
    std::vector<Sorted> work(ThreadCount(options.threads, options.bootstrap));
    std::vector<std::vector<uint32_t>> counts(work.size());
    ParallelFor(options.bootstrap, options.threads, [&](int b, int thread) {
      std::mt19937_64 rng(ItemSeed(options.seed, 1, static_cast<uint64_t>(b)));
      Sorted& r = work[thread];
      Resample(s.x, rng, &counts[thread], &r.x);
      r.Index();
      std::string f;
      const TailFit t = Scan(r, discrete, inner, &f, inner.fixed_xmin == 0.0);
      if (t.ok) alphas[b] = t.alpha;
    });
    std::vector<double> ok;
    for (double a : alphas) {
      if (std::isfinite(a)) ok.push_back(a);
    }
    fit.bootstrap_used = static_cast<int>(ok.size());
    if (ok.size() >= 2) {
      std::sort(ok.begin(), ok.end());
      auto quantile = [&](double q) {
        const double h = q * (ok.size() - 1);
        const size_t lo = static_cast<size_t>(std::floor(h));
        const size_t hi = std::min(lo + 1, ok.size() - 1);
        return ok[lo] + (h - lo) * (ok[hi] - ok[lo]);
      };
      fit.ci95_lo = quantile(0.025);
      fit.ci95_hi = quantile(0.975);
    } else {
      fit.flags.push_back("bootstrap_failed");
    }
  }

  // Clauset's goodness of fit: synthetic sets from the fitted model above x_min and the data
  // below it, each fitted the same way; p = fraction with a KS distance >= the data's.
  if (options.gof_resamples > 0) {
    const PowerLawSampler sampler(best.xmin, best.alpha, discrete);
    const size_t n = s.n(), below = best.start;
    std::vector<int> worse(options.gof_resamples, -1);
    std::vector<Sorted> work(ThreadCount(options.threads, options.gof_resamples));
    std::vector<std::vector<uint32_t>> counts(work.size());
    ParallelFor(options.gof_resamples, options.threads, [&](int b, int thread) {
      std::mt19937_64 rng(ItemSeed(options.seed, 2, static_cast<uint64_t>(b)));
      Sorted& r = work[thread];
      // How many come from the model: Binomial(n, n_tail / n); the rest are drawn from the data
      // below x_min. Both parts come out sorted, and every value below x_min is below the tail.
      const size_t from_model =
          below == 0 ? n : std::binomial_distribution<size_t>(n, m / static_cast<double>(n))(rng);
      std::vector<uint32_t>& c = counts[thread];
      c.assign(below, 0);
      if (below > 0) {
        std::uniform_int_distribution<size_t> pick(0, below - 1);
        for (size_t i = from_model; i < n; ++i) ++c[pick(rng)];
      }
      r.x.clear();
      for (size_t i = 0; i < below; ++i) r.x.insert(r.x.end(), c[i], s.x[i]);
      sampler.SortedSample(from_model, rng, &r.x);
      r.Index();
      std::string f;
      const TailFit t = Scan(r, discrete, options, &f);
      if (t.ok) worse[b] = t.ks >= best.ks ? 1 : 0;
    });
    int used = 0, count = 0;
    for (int w : worse) {
      if (w >= 0) {
        ++used;
        count += w;
      }
    }
    fit.gof_used = used;
    if (used > 0) {
      fit.gof_p = static_cast<double>(count) / used;
    } else {
      fit.flags.push_back("gof_failed");
    }
  }

  if (options.compare) {
    const std::vector<double> tail(s.x.begin() + static_cast<long>(best.start), s.x.end());
    fit.comparisons = Compare(tail, best.xmin, best.alpha, discrete);
  }
  return fit;
}

Cutoff CutoffE0(const std::vector<double>& values) {
  Cutoff c;
  double n = 0, s1 = 0, s2 = 0;
  for (double v : values) {
    if (!std::isfinite(v)) continue;
    n += 1;
    s1 += v;
    s2 += v * v;
  }
  if (n == 0) {
    c.flag = "no_data";
    return c;
  }
  if (!(s1 > 0)) {
    c.flag = "nonpositive_mean";
    return c;
  }
  c.ok = true;
  c.e0 = (s2 / n) / (2.0 * s1 / n);
  return c;
}

double PowerLawDensity(const PowerLawFit& fit, double x) {
  if (!fit.ok || !(x >= fit.xmin)) return kNaN;
  const double share = static_cast<double>(fit.n_tail) / static_cast<double>(fit.n);
  if (fit.discrete) return share * std::pow(x, -fit.exponent) / HurwitzZeta(fit.exponent, fit.xmin);
  return share * (fit.exponent - 1.0) / fit.xmin * std::pow(x / fit.xmin, -fit.exponent);
}

BinnedPdf LogBinnedPdf(const std::vector<double>& values, bool discrete, int bins_per_decade) {
  BinnedPdf pdf;
  std::vector<double> v;
  for (double x : values) {
    if (std::isfinite(x) && x > 0) v.push_back(x);
  }
  if (v.empty() || bins_per_decade < 1) return pdf;
  std::sort(v.begin(), v.end());
  const double n = static_cast<double>(v.size());
  double lo = discrete ? v.front() - 0.5 : v.front();
  const double hi = discrete ? v.back() + 0.5 : v.back() * (1 + 1e-12);
  if (!(hi > lo)) return pdf;
  const double step = 1.0 / bins_per_decade;
  size_t i = 0;
  double log_lo = std::log10(lo);
  while (i < v.size()) {
    double edge_hi = std::pow(10.0, log_lo + step);
    if (discrete) edge_hi = std::max(std::floor(edge_hi) + 0.5, lo + 1.0);  // whole integers
    size_t j = i;
    while (j < v.size() && v[j] < edge_hi) ++j;
    const double count = static_cast<double>(j - i);
    if (count > 0) {
      const double width = edge_hi - lo;
      pdf.x.push_back(std::sqrt(std::max(lo, discrete ? 0.5 : lo) * edge_hi));
      pdf.density.push_back(count / (n * width));
      pdf.error.push_back(count / (n * width) / std::sqrt(count));
    }
    lo = edge_hi;
    log_lo = std::log10(lo);
    i = j;
    if (lo > hi) break;
  }
  return pdf;
}

}  // namespace fringe
