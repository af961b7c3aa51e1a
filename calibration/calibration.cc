#include "calibration/calibration.h"

#include <Eigen/Dense>
#include <algorithm>
#include <cmath>
#include <functional>
#include <limits>
#include <numeric>
#include <random>
#include <stdexcept>

#include "util/json_reader.h"
#include "util/option_util.h"

namespace fringe {
namespace {

constexpr char kSchema[] = "fringe.calibration/1";
constexpr int kSigmaGridPoints = 64;
constexpr double kAutoTolerance = 0.02;  // auto: within 2 % of the best CV error is a tie

// ---------------------------------------------------------------- Student t (incomplete beta)

// Continued fraction of the regularised incomplete beta function (modified Lentz).
double BetaContinuedFraction(double a, double b, double x) {
  constexpr double kTiny = 1e-300;
  double c = 1.0;
  double d = 1.0 - (a + b) * x / (a + 1.0);
  if (std::fabs(d) < kTiny) d = kTiny;
  d = 1.0 / d;
  double h = d;
  for (int m = 1; m <= 10000; ++m) {
    const double m2 = 2.0 * m;
    double aa = m * (b - m) * x / ((a + m2 - 1.0) * (a + m2));
    d = 1.0 + aa * d;
    if (std::fabs(d) < kTiny) d = kTiny;
    c = 1.0 + aa / c;
    if (std::fabs(c) < kTiny) c = kTiny;
    d = 1.0 / d;
    h *= d * c;
    aa = -(a + m) * (a + b + m) * x / ((a + m2) * (a + m2 + 1.0));
    d = 1.0 + aa * d;
    if (std::fabs(d) < kTiny) d = kTiny;
    c = 1.0 + aa / c;
    if (std::fabs(c) < kTiny) c = kTiny;
    d = 1.0 / d;
    const double delta = d * c;
    h *= delta;
    if (std::fabs(delta - 1.0) < 1e-15) break;
  }
  return h;
}

double RegularizedIncompleteBeta(double a, double b, double x) {
  if (x <= 0.0) return 0.0;
  if (x >= 1.0) return 1.0;
  const double log_front =
      std::lgamma(a + b) - std::lgamma(a) - std::lgamma(b) + a * std::log(x) + b * std::log1p(-x);
  if (x < (a + 1.0) / (a + b + 2.0))
    return std::exp(log_front) * BetaContinuedFraction(a, b, x) / a;
  return 1.0 - std::exp(log_front) * BetaContinuedFraction(b, a, 1.0 - x) / b;
}

double StudentTCdf(double t, double dof) {
  const double tail = 0.5 * RegularizedIncompleteBeta(0.5 * dof, 0.5, dof / (dof + t * t));
  return t >= 0.0 ? 1.0 - tail : tail;
}

// ---------------------------------------------------------------- data in scaled units

// Points in units where max G^2 = max P = 1, with weights (1/sigma^2 scaled, or 1).
struct Scaled {
  std::vector<double> g, p, w;
  double g_scale = 1.0, p_scale = 1.0;
  bool weighted = false;
};

// A model fitted in scaled units.
struct ScaledFit {
  CalibrationModel model = CalibrationModel::kLinear;
  Eigen::VectorXd theta;       // linear: a; affine: a, b; power: a, b
  Eigen::MatrixXd covariance;  // of theta (scaled), s^2 (J^T W J)^-1; empty for monotone
  std::vector<double> knot_g, knot_p, knot_d;  // monotone, scaled
  double chi2 = 0.0;                           // weighted sum of squared residuals
  int dof = 0;                                 // points - parameters

  double Curve(double g) const {
    switch (model) {
      case CalibrationModel::kLinear:
        return theta(0) * g;
      case CalibrationModel::kAffine:
        return theta(0) * g + theta(1);
      case CalibrationModel::kPower:
        return g > 0.0 ? theta(0) * std::pow(g, theta(1)) : 0.0;
      case CalibrationModel::kMonotone:
      case CalibrationModel::kAuto:
        break;
    }
    const size_t k = knot_g.size();
    if (k == 1) return knot_p[0];
    if (g <= knot_g[0]) return knot_p[0] + knot_d[0] * (g - knot_g[0]);
    if (g >= knot_g[k - 1]) return knot_p[k - 1] + knot_d[k - 1] * (g - knot_g[k - 1]);
    const size_t i = std::upper_bound(knot_g.begin(), knot_g.end(), g) - knot_g.begin() - 1;
    const double h = knot_g[i + 1] - knot_g[i];
    const double t = (g - knot_g[i]) / h;
    const double t2 = t * t, t3 = t2 * t;
    return (2 * t3 - 3 * t2 + 1) * knot_p[i] + (t3 - 2 * t2 + t) * h * knot_d[i] +
           (-2 * t3 + 3 * t2) * knot_p[i + 1] + (t3 - t2) * h * knot_d[i + 1];
  }
  int ParameterCount() const {
    return model == CalibrationModel::kMonotone ? static_cast<int>(knot_g.size())
                                                : static_cast<int>(theta.size());
  }
};

Scaled Subset(const Scaled& all, const std::vector<int>& index) {
  Scaled s;
  s.g_scale = all.g_scale;
  s.p_scale = all.p_scale;
  s.weighted = all.weighted;
  for (int i : index) {
    s.g.push_back(all.g[i]);
    s.p.push_back(all.p[i]);
    s.w.push_back(all.w[i]);
  }
  return s;
}

// Weighted linear least squares p ~ X theta by column-pivoting QR; covariance from R.
ScaledFit FitLinearDesign(const Scaled& d, CalibrationModel model) {
  const int n = static_cast<int>(d.g.size());
  const int k = model == CalibrationModel::kLinear ? 1 : 2;
  if (n < k + 1) {
    throw std::invalid_argument(ToString(model) + " model: needs at least " +
                                std::to_string(k + 1) + " points, has " + std::to_string(n));
  }
  Eigen::MatrixXd x(n, k);
  Eigen::VectorXd y(n);
  for (int i = 0; i < n; ++i) {
    const double sw = std::sqrt(d.w[i]);
    x(i, 0) = sw * d.g[i];
    if (k == 2) x(i, 1) = sw;
    y(i) = sw * d.p[i];
  }
  Eigen::ColPivHouseholderQR<Eigen::MatrixXd> qr(x);
  qr.setThreshold(1e-12);
  if (qr.rank() < k) {
    throw std::invalid_argument(ToString(model) +
                                " model: the design is rank-deficient (G^2 does not vary)");
  }
  ScaledFit f;
  f.model = model;
  f.theta = qr.solve(y);
  f.chi2 = (x * f.theta - y).squaredNorm();
  f.dof = n - k;
  // (X^T X)^-1 = P R^-1 R^-T P^T.
  const Eigen::MatrixXd r = qr.matrixR().topLeftCorner(k, k).triangularView<Eigen::Upper>();
  const Eigen::MatrixXd r_inv =
      r.triangularView<Eigen::Upper>().solve(Eigen::MatrixXd::Identity(k, k));
  const Eigen::MatrixXd perm = qr.colsPermutation();
  f.covariance = perm * r_inv * r_inv.transpose() * perm.transpose();
  return f;
}

ScaledFit FitPower(const Scaled& d) {
  // Points with G^2 > 0 only: (G^2)^b is undefined below.
  std::vector<int> use;
  for (size_t i = 0; i < d.g.size(); ++i) {
    if (d.g[i] > 0.0) use.push_back(static_cast<int>(i));
  }
  if (use.size() < 3) {
    throw std::invalid_argument("power model: needs at least 3 points with G^2 > 0, has " +
                                std::to_string(use.size()));
  }
  // Start from the log-log line through points with P > 0.
  double sx = 0, sy = 0, sxx = 0, sxy = 0;
  int m = 0;
  for (int i : use) {
    if (d.p[i] <= 0.0) continue;
    const double lx = std::log(d.g[i]), ly = std::log(d.p[i]);
    sx += lx;
    sy += ly;
    sxx += lx * lx;
    sxy += lx * ly;
    ++m;
  }
  double b = 1.0, a = 1.0;
  if (m >= 2 && m * sxx - sx * sx > 1e-12 * m * sxx) {
    b = (m * sxy - sx * sy) / (m * sxx - sx * sx);
    a = std::exp((sy - b * sx) / m);
  }
  auto chi2_of = [&](double aa, double bb) {
    double c = 0.0;
    for (int i : use) {
      const double r = d.p[i] - aa * std::pow(d.g[i], bb);
      c += d.w[i] * r * r;
    }
    return c;
  };
  // Levenberg-Marquardt on (a, b).
  double lambda = 1e-3;
  double chi2 = chi2_of(a, b);
  Eigen::Matrix2d jtj;
  for (int iter = 0; iter < 500; ++iter) {
    jtj.setZero();
    Eigen::Vector2d jtr = Eigen::Vector2d::Zero();
    for (int i : use) {
      const double gb = std::pow(d.g[i], b);
      const double j0 = gb, j1 = a * gb * std::log(d.g[i]);
      const double r = d.p[i] - a * gb;
      jtj(0, 0) += d.w[i] * j0 * j0;
      jtj(0, 1) += d.w[i] * j0 * j1;
      jtj(1, 1) += d.w[i] * j1 * j1;
      jtr(0) += d.w[i] * j0 * r;
      jtr(1) += d.w[i] * j1 * r;
    }
    jtj(1, 0) = jtj(0, 1);
    bool improved = false;
    for (int tries = 0; tries < 30 && !improved; ++tries) {
      Eigen::Matrix2d damped = jtj;
      damped(0, 0) *= 1.0 + lambda;
      damped(1, 1) *= 1.0 + lambda;
      const Eigen::Vector2d step = damped.ldlt().solve(jtr);
      const double na = a + step(0), nb = b + step(1);
      const double nc = std::isfinite(na) && std::isfinite(nb) ? chi2_of(na, nb)
                                                               : std::numeric_limits<double>::max();
      if (nc <= chi2) {
        const double rel = (chi2 - nc) / std::max(chi2, 1e-300);
        a = na;
        b = nb;
        chi2 = nc;
        lambda = std::max(lambda / 10.0, 1e-12);
        improved = true;
        if (rel < 1e-14 && step.norm() < 1e-12 * (1.0 + std::fabs(a) + std::fabs(b))) iter = 500;
      } else {
        lambda *= 10.0;
      }
    }
    if (!improved) break;
  }
  // Covariance at the optimum (undamped).
  jtj.setZero();
  for (int i : use) {
    const double gb = std::pow(d.g[i], b);
    const double j0 = gb, j1 = a * gb * std::log(d.g[i]);
    jtj(0, 0) += d.w[i] * j0 * j0;
    jtj(0, 1) += d.w[i] * j0 * j1;
    jtj(1, 1) += d.w[i] * j1 * j1;
  }
  jtj(1, 0) = jtj(0, 1);
  ScaledFit f;
  f.model = CalibrationModel::kPower;
  f.theta = Eigen::Vector2d(a, b);
  Eigen::JacobiSVD<Eigen::Matrix2d> svd(jtj, Eigen::ComputeFullU | Eigen::ComputeFullV);
  if (svd.singularValues()(1) <= 1e-14 * svd.singularValues()(0)) {
    throw std::invalid_argument("power model: exponent and prefactor are not separable here");
  }
  f.covariance = jtj.inverse();
  f.chi2 = chi2;
  f.dof = static_cast<int>(use.size()) - 2;
  return f;
}

// Weighted isotonic (non-decreasing) regression, then at most `max_knots` knots, then
// Fritsch-Carlson slopes.
ScaledFit FitMonotone(const Scaled& d, int max_knots) {
  const size_t n = d.g.size();
  if (n < 2) throw std::invalid_argument("monotone model: needs at least 2 points");
  std::vector<int> order(n);
  std::iota(order.begin(), order.end(), 0);
  std::sort(order.begin(), order.end(), [&](int i, int j) { return d.g[i] < d.g[j]; });
  struct Block {
    double wg = 0, wp = 0, w = 0;
    double G() const { return wg / w; }
    double P() const { return wp / w; }
  };
  std::vector<Block> blocks;
  for (size_t k = 0; k < n; ++k) {
    const int i = order[k];
    Block b{d.w[i] * d.g[i], d.w[i] * d.p[i], d.w[i]};
    // Equal G^2 must share a block: the curve is a function of G^2.
    if (!blocks.empty() && d.g[i] == d.g[order[k - 1]]) {
      blocks.back().wg += b.wg;
      blocks.back().wp += b.wp;
      blocks.back().w += b.w;
    } else {
      blocks.push_back(b);
    }
    while (blocks.size() >= 2 && blocks[blocks.size() - 2].P() > blocks.back().P()) {
      Block last = blocks.back();
      blocks.pop_back();
      blocks.back().wg += last.wg;
      blocks.back().wp += last.wp;
      blocks.back().w += last.w;
    }
  }
  // Fewer knots: consecutive groups of blocks (averages of ordered blocks keep the order).
  const size_t m = blocks.size();
  if (static_cast<int>(m) > max_knots) {
    std::vector<Block> merged;
    for (int j = 0; j < max_knots; ++j) {
      Block g;
      for (size_t k = j * m / max_knots; k < (j + 1) * m / max_knots; ++k) {
        g.wg += blocks[k].wg;
        g.wp += blocks[k].wp;
        g.w += blocks[k].w;
      }
      merged.push_back(g);
    }
    blocks = merged;
  }
  ScaledFit f;
  f.model = CalibrationModel::kMonotone;
  for (const Block& b : blocks) {
    f.knot_g.push_back(b.G());
    f.knot_p.push_back(b.P());
  }
  const size_t k = f.knot_g.size();
  f.knot_d.assign(k, 0.0);
  if (k >= 2) {
    std::vector<double> delta(k - 1);
    for (size_t i = 0; i + 1 < k; ++i) {
      delta[i] = (f.knot_p[i + 1] - f.knot_p[i]) / (f.knot_g[i + 1] - f.knot_g[i]);
    }
    f.knot_d[0] = delta[0];
    f.knot_d[k - 1] = delta[k - 2];
    for (size_t i = 1; i + 1 < k; ++i) {
      if (delta[i - 1] <= 0.0 || delta[i] <= 0.0) {
        f.knot_d[i] = 0.0;
      } else {
        // Fritsch-Butland weighted harmonic mean: monotone and C1.
        const double h0 = f.knot_g[i] - f.knot_g[i - 1], h1 = f.knot_g[i + 1] - f.knot_g[i];
        const double w1 = 2 * h1 + h0, w2 = h1 + 2 * h0;
        f.knot_d[i] = (w1 + w2) / (w1 / delta[i - 1] + w2 / delta[i]);
      }
    }
  }
  for (size_t i = 0; i < n; ++i) {
    const double r = d.p[i] - f.Curve(d.g[i]);
    f.chi2 += d.w[i] * r * r;
  }
  f.dof = static_cast<int>(n) - static_cast<int>(k);
  return f;
}

ScaledFit FitModel(const Scaled& d, CalibrationModel model, const CalibrationOptions& o) {
  switch (model) {
    case CalibrationModel::kLinear:
    case CalibrationModel::kAffine:
      return FitLinearDesign(d, model);
    case CalibrationModel::kPower:
      return FitPower(d);
    case CalibrationModel::kMonotone:
      return FitMonotone(d, o.monotone_knots);
    case CalibrationModel::kAuto:
      break;
  }
  throw std::logic_error("FitModel: auto is resolved before fitting");
}

double WeightedRmse(const std::vector<double>& err, const std::vector<double>& w) {
  double s = 0, sw = 0;
  for (size_t i = 0; i < err.size(); ++i) {
    s += w[i] * err[i] * err[i];
    sw += w[i];
  }
  return sw > 0 ? std::sqrt(s / sw) : 0.0;
}

// Cross-validated RMS error of P: relative, or absolute in scaled units. Held-out points
// outside the training G^2 range are not predicted (the calibration would refuse them).
double CrossValidate(const Scaled& d, CalibrationModel model, const CalibrationOptions& o) {
  const int n = static_cast<int>(d.g.size());
  const int folds = o.folds > 0 ? std::min(o.folds, n) : (n <= 60 ? n : 10);
  std::vector<int> fold_of(n);
  for (int i = 0; i < n; ++i) fold_of[i] = i % folds;
  std::mt19937_64 rng(o.seed);
  std::shuffle(fold_of.begin(), fold_of.end(), rng);
  std::vector<double> err, w;
  for (int f = 0; f < folds; ++f) {
    std::vector<int> train, test;
    for (int i = 0; i < n; ++i) (fold_of[i] == f ? test : train).push_back(i);
    const Scaled part = Subset(d, train);
    const ScaledFit fit = FitModel(part, model, o);
    const auto [lo, hi] = std::minmax_element(part.g.begin(), part.g.end());
    for (int i : test) {
      // A calibration never extrapolates (Predict refuses), so neither does its test.
      if (d.g[i] < *lo || d.g[i] > *hi) continue;
      if (o.cv_relative) {
        // Points with no load or no measurable G^2 have no relative error to speak of.
        if (d.p[i] <= 0.0 || d.g[i] <= 0.0) continue;
        // Capped at 100 %: a load the noise hides counts as lost, whatever the model guesses.
        err.push_back(std::min(1.0, std::fabs(fit.Curve(d.g[i]) - d.p[i]) / d.p[i]));
        w.push_back(1.0);
      } else {
        err.push_back(fit.Curve(d.g[i]) - d.p[i]);
        w.push_back(d.w[i]);
      }
    }
  }
  return WeightedRmse(err, w);
}

double Quantile(std::vector<double> v, double q) {
  std::sort(v.begin(), v.end());
  const double pos = q * (v.size() - 1);
  const size_t i = static_cast<size_t>(std::floor(pos));
  if (i + 1 >= v.size()) return v.back();
  return v[i] + (pos - i) * (v[i + 1] - v[i]);
}

// Unscaled parameters and the Jacobian d(unscaled)/d(scaled theta).
void Unscale(
    const ScaledFit& f, double gs, double ps, Eigen::VectorXd* value, Eigen::MatrixXd* jacobian) {
  const int k = static_cast<int>(f.theta.size());
  *value = f.theta;
  *jacobian = Eigen::MatrixXd::Identity(k, k);
  switch (f.model) {
    case CalibrationModel::kLinear:
      (*value)(0) = f.theta(0) * ps / gs;
      (*jacobian)(0, 0) = ps / gs;
      break;
    case CalibrationModel::kAffine:
      (*value)(0) = f.theta(0) * ps / gs;
      (*value)(1) = f.theta(1) * ps;
      (*jacobian)(0, 0) = ps / gs;
      (*jacobian)(1, 1) = ps;
      break;
    case CalibrationModel::kPower: {
      const double a = f.theta(0) * ps * std::pow(gs, -f.theta(1));
      (*value)(0) = a;
      (*jacobian)(0, 0) = ps * std::pow(gs, -f.theta(1));
      (*jacobian)(0, 1) = -a * std::log(gs);
      break;
    }
    default:
      break;
  }
}

std::vector<double> SigmaGrid(double lo, double hi) {
  std::vector<double> g(kSigmaGridPoints);
  const bool log_spaced = lo > 0.0 && hi / lo > 10.0;
  for (int i = 0; i < kSigmaGridPoints; ++i) {
    const double t = static_cast<double>(i) / (kSigmaGridPoints - 1);
    g[i] = log_spaced ? lo * std::pow(hi / lo, t) : lo + t * (hi - lo);
  }
  g.front() = lo;
  g.back() = hi;
  return g;
}

double Interpolate(const std::vector<double>& x, const std::vector<double>& y, double at) {
  if (x.empty()) return 0.0;
  if (at <= x.front()) return y.front();
  if (at >= x.back()) return y.back();
  const size_t i = std::upper_bound(x.begin(), x.end(), at) - x.begin() - 1;
  const double t = (at - x[i]) / (x[i + 1] - x[i]);
  return y[i] + t * (y[i + 1] - y[i]);
}

void CheckPoints(const std::vector<CalibrationPoint>& points) {
  auto where = [&](size_t i) {
    return points[i].row.empty() ? "point " + std::to_string(i + 1) : points[i].row;
  };
  if (points.size() < 3) {
    throw std::invalid_argument("a calibration needs at least 3 (G2, P) points, got " +
                                std::to_string(points.size()));
  }
  int with_sigma = 0;
  for (size_t i = 0; i < points.size(); ++i) {
    const CalibrationPoint& p = points[i];
    if (!std::isfinite(p.g2)) {
      throw std::invalid_argument(where(i) + ": g2 = " + FormatValue(p.g2) + ": must be finite");
    }
    if (!std::isfinite(p.pressure)) {
      throw std::invalid_argument(where(i) + ": pressure = " + FormatValue(p.pressure) +
                                  ": must be finite");
    }
    if (p.g2 < 0.0) {
      throw std::invalid_argument(where(i) + ": g2 = " + FormatValue(p.g2) + ": must be >= 0");
    }
    if (p.pressure < 0.0) {
      throw std::invalid_argument(where(i) + ": pressure = " + FormatValue(p.pressure) +
                                  ": must be >= 0");
    }
    if (p.sigma) {
      if (!std::isfinite(*p.sigma) || *p.sigma <= 0.0) {
        throw std::invalid_argument(where(i) + ": sigma = " + FormatValue(*p.sigma) +
                                    ": must be finite and > 0");
      }
      ++with_sigma;
    }
  }
  if (with_sigma != 0 && with_sigma != static_cast<int>(points.size())) {
    for (size_t i = 0; i < points.size(); ++i) {
      if (!points[i].sigma) {
        throw std::invalid_argument(where(i) + ": sigma missing (give it on every row or on none)");
      }
    }
  }
  const auto [gmin, gmax] = std::minmax_element(
      points.begin(), points.end(),
      [](const CalibrationPoint& a, const CalibrationPoint& b) { return a.g2 < b.g2; });
  if (gmin->g2 == gmax->g2) {
    throw std::invalid_argument("all " + std::to_string(points.size()) + " points have G2 = " +
                                FormatValue(gmin->g2) + ": G2 must vary to calibrate");
  }
  double pmax = 0.0;
  for (const CalibrationPoint& p : points) pmax = std::max(pmax, p.pressure);
  if (pmax == 0.0) throw std::invalid_argument("every pressure is 0: nothing to calibrate");
}

}  // namespace

std::string ToString(CalibrationModel model) {
  switch (model) {
    case CalibrationModel::kLinear:
      return "linear";
    case CalibrationModel::kAffine:
      return "affine";
    case CalibrationModel::kPower:
      return "power";
    case CalibrationModel::kMonotone:
      return "monotone";
    case CalibrationModel::kAuto:
      return "auto";
  }
  return "?";
}

CalibrationModel CalibrationModelFromString(const std::string& name) {
  return EnumFromName(
      name,
      {CalibrationModel::kLinear, CalibrationModel::kAffine, CalibrationModel::kPower,
       CalibrationModel::kMonotone, CalibrationModel::kAuto},
      "calibration model");
}

double StudentTQuantile(double p, double dof) {
  if (!(p > 0.0 && p < 1.0) || !(dof > 0.0)) {
    throw std::invalid_argument("StudentTQuantile: needs 0 < p < 1 and dof > 0");
  }
  if (p < 0.5) return -StudentTQuantile(1.0 - p, dof);
  double lo = 0.0, hi = 1.0;
  while (StudentTCdf(hi, dof) < p) hi *= 2.0;
  for (int i = 0; i < 200 && hi - lo > 1e-13 * hi; ++i) {
    const double mid = 0.5 * (lo + hi);
    (StudentTCdf(mid, dof) < p ? lo : hi) = mid;
  }
  return 0.5 * (lo + hi);
}

void CalibrationOptions::Check() const {
  const char* t = "CalibrationOptions";
  if (!(confidence > 0.0 && confidence < 1.0)) {
    ThrowOptionError(t, "confidence", FormatValue(confidence), "in (0, 1)");
  }
  if (bootstrap != 0 && (bootstrap < 20 || bootstrap > 1000000)) {
    ThrowOptionError(t, "bootstrap", std::to_string(bootstrap), "0 or in [20, 1000000]");
  }
  if (folds != 0 && (folds < 2 || folds > 1000)) {
    ThrowOptionError(t, "folds", std::to_string(folds), "0 or in [2, 1000]");
  }
  if (!(min_elasticity > 0.0 && min_elasticity <= 10.0)) {
    ThrowOptionError(t, "min_elasticity", FormatValue(min_elasticity), "in (0, 10]");
  }
  if (!(relative_elasticity >= 0.0 && relative_elasticity < 1.0)) {
    ThrowOptionError(t, "relative_elasticity", FormatValue(relative_elasticity), "in [0, 1)");
  }
  if (bin_points < 1 || bin_points > 1000) {
    ThrowOptionError(t, "bin_points", std::to_string(bin_points), "in [1, 1000]");
  }
  if (monotone_knots < 2 || monotone_knots > 1000) {
    ThrowOptionError(t, "monotone_knots", std::to_string(monotone_knots), "in [2, 1000]");
  }
  if (g2_unit.empty()) ThrowOptionError(t, "g2_unit", "\"\"", "a non-empty unit name");
  if (pressure_unit.empty()) ThrowOptionError(t, "pressure_unit", "\"\"", "a non-empty unit name");
}

nlohmann::json CalibrationOptionsToJson(const CalibrationOptions& o) {
  return {{"model", ToString(o.model)},
          {"confidence", o.confidence},
          {"bootstrap", o.bootstrap},
          {"seed", o.seed},
          {"folds", o.folds},
          {"cv_relative", o.cv_relative},
          {"detect_saturation", o.detect_saturation},
          {"min_elasticity", o.min_elasticity},
          {"relative_elasticity", o.relative_elasticity},
          {"bin_points", o.bin_points},
          {"monotone_knots", o.monotone_knots},
          {"g2_unit", o.g2_unit},
          {"pressure_unit", o.pressure_unit}};
}

namespace {

CalibrationOptions ReadCalibrationOptions(JsonObjectReader& r) {
  CalibrationOptions o;
  o.model = CalibrationModelFromString(
      r.Choice("model", "auto", {"linear", "affine", "power", "monotone", "auto"}));
  o.confidence = r.Number("confidence", o.confidence, Bounds{0.0, 1.0, true, true});
  o.bootstrap = r.Integer("bootstrap", o.bootstrap, 0, 1000000);
  o.seed = r.Unsigned("seed", o.seed);
  o.folds = r.Integer("folds", o.folds, 0, 1000);
  o.cv_relative = r.Bool("cv_relative", o.cv_relative);
  o.detect_saturation = r.Bool("detect_saturation", o.detect_saturation);
  o.min_elasticity = r.Number("min_elasticity", o.min_elasticity, Bounds::LeftOpen(0.0, 10.0));
  o.relative_elasticity =
      r.Number("relative_elasticity", o.relative_elasticity, Bounds{0.0, 1.0, false, true});
  o.bin_points = r.Integer("bin_points", o.bin_points, 1, 1000);
  o.monotone_knots = r.Integer("monotone_knots", o.monotone_knots, 2, 1000);
  o.g2_unit = r.String("g2_unit", o.g2_unit);
  o.pressure_unit = r.String("pressure_unit", o.pressure_unit);
  r.Finish();
  try {
    o.Check();
  } catch (const std::invalid_argument& e) {
    throw std::runtime_error(r.source() + ": " + r.pointer() + ": " + e.what());
  }
  return o;
}

}  // namespace

CalibrationOptions CalibrationOptionsFromJson(const nlohmann::json& json,
                                              const std::string& source) {
  JsonObjectReader r(json, "", source);
  return ReadCalibrationOptions(r);
}

namespace {

// The points binned by load, and the valid range as the last bin kept.
struct LoadBins {
  std::vector<std::vector<int>> members;  // point indices, bins by rising P
  std::vector<double> g, p;               // each bin's mean scaled G^2 and P
  size_t last_kept = 0;                   // the last bin inside the valid range
};

// What a fit works on: every point and those in the valid range, scaled, and their load bins.
struct FitData {
  Scaled all;           // every point
  double mean_w = 1.0;  // the mean of the raw weights, which all.w were divided by
  LoadBins bins;
  Scaled d;  // the points of the bins up to bins.last_kept
};

// Every point in scaled units; `mean_w` receives the mean raw weight.
Scaled ScalePoints(const std::vector<CalibrationPoint>& points, double* mean_w) {
  Scaled all;
  for (const CalibrationPoint& p : points) all.g.push_back(p.g2);
  all.g_scale = *std::max_element(all.g.begin(), all.g.end());
  all.p_scale = 0.0;
  for (const CalibrationPoint& p : points) all.p_scale = std::max(all.p_scale, p.pressure);
  all.weighted = points[0].sigma.has_value();
  for (size_t i = 0; i < points.size(); ++i) {
    all.g[i] /= all.g_scale;
    all.p.push_back(points[i].pressure / all.p_scale);
    all.w.push_back(all.weighted ? std::pow(all.p_scale / *points[i].sigma, 2) : 1.0);
  }
  // Weights normalised to mean 1, so that their scale never matters.
  *mean_w = std::accumulate(all.w.begin(), all.w.end(), 0.0) / all.w.size();
  for (double& w : all.w) w /= *mean_w;
  return all;
}

// Load bins (step 2 of the header): the points of one repeated load each, or bin_points points
// by rising P when no load repeats. Every bin is kept.
LoadBins BinByLoad(const Scaled& all, const CalibrationOptions& options) {
  const size_t n = all.p.size();
  std::vector<int> by_p(n);
  std::iota(by_p.begin(), by_p.end(), 0);
  std::stable_sort(by_p.begin(), by_p.end(), [&](int a, int b) { return all.p[a] < all.p[b]; });
  bool repeated = false;
  for (size_t k = 1; k < n; ++k) {
    if (std::fabs(all.p[by_p[k]] - all.p[by_p[k - 1]]) <= 1e-9) repeated = true;
  }
  LoadBins out;
  std::vector<std::vector<int>>& bins = out.members;
  for (size_t k = 0; k < n; ++k) {
    const int i = by_p[k];
    const bool new_bin =
        bins.empty() || (repeated ? std::fabs(all.p[i] - all.p[bins.back().front()]) > 1e-9
                                  : static_cast<int>(bins.back().size()) >= options.bin_points);
    if (new_bin) bins.emplace_back();
    bins.back().push_back(i);
  }
  out.g.assign(bins.size(), 0.0);
  out.p.assign(bins.size(), 0.0);
  for (size_t b = 0; b < bins.size(); ++b) {
    for (int i : bins[b]) {
      out.g[b] += all.g[i] / bins[b].size();
      out.p[b] += all.p[i] / bins[b].size();
    }
  }
  out.last_kept = bins.size() - 1;
  return out;
}

// The valid range's last bin: with detect_saturation, the last whose step from the bin before
// keeps d ln G^2 / d ln P above min_elasticity and relative_elasticity x the median so far.
size_t LastKeptBin(const LoadBins& bins, const CalibrationOptions& options) {
  size_t last_kept = bins.last_kept;
  if (!options.detect_saturation) return last_kept;
  const std::vector<double>& bin_g = bins.g;
  const std::vector<double>& bin_p = bins.p;
  int anchor = -1;
  int last_accepted = -1;
  std::vector<double> accepted;  // elasticities of the accepted steps
  for (size_t b = 0; b < bins.members.size(); ++b) {
    if (bin_g[b] <= 0.0 || bin_p[b] <= 0.0) continue;
    if (anchor < 0) {
      anchor = last_accepted = static_cast<int>(b);
      continue;
    }
    const double e = std::log(bin_g[b] / bin_g[anchor]) / std::log(bin_p[b] / bin_p[anchor]);
    double bound = options.min_elasticity;
    if (!accepted.empty()) {
      std::vector<double> sorted = accepted;
      std::sort(sorted.begin(), sorted.end());
      const size_t h = sorted.size() / 2;
      const double median = sorted.size() % 2 == 1 ? sorted[h] : 0.5 * (sorted[h - 1] + sorted[h]);
      bound = std::max(bound, options.relative_elasticity * median);
    }
    if (e >= bound) {
      accepted.push_back(e);
      anchor = last_accepted = static_cast<int>(b);
    }
  }
  if (last_accepted >= 0) last_kept = static_cast<size_t>(last_accepted);
  return last_kept;
}

// The points of the kept bins, with the counts and the saturation warning; throws when they
// cannot be fitted.
Scaled KeptPoints(const FitData& data, const CalibrationOptions& options, Calibration* cal) {
  const Scaled& all = data.all;
  const LoadBins& bins = data.bins;
  const size_t n = all.g.size();
  std::vector<int> kept;
  for (size_t b = 0; b <= bins.last_kept; ++b) {
    kept.insert(kept.end(), bins.members[b].begin(), bins.members[b].end());
  }
  std::sort(kept.begin(), kept.end());
  cal->points_used = static_cast<int>(kept.size());
  cal->points_excluded = static_cast<int>(n - kept.size());
  cal->saturation_detected = cal->points_excluded > 0;
  if (cal->saturation_detected) {
    cal->warnings.push_back(
        std::to_string(cal->points_excluded) + " point(s) beyond the end of the G2 response (P > " +
        FormatValue(bins.p[bins.last_kept] * all.p_scale) + " " + options.pressure_unit +
        ", where d ln G2 / d ln P falls below " + FormatValue(options.min_elasticity) + " or " +
        FormatValue(options.relative_elasticity) +
        " x its value at lower loads) excluded from the fit");
  }
  Scaled d = Subset(all, kept);
  {
    std::vector<double> kept_g = d.g;
    if (*std::max_element(kept_g.begin(), kept_g.end()) ==
        *std::min_element(kept_g.begin(), kept_g.end())) {
      throw std::invalid_argument(
          "the points inside the valid range all have the same G2: G2 does not rise with P "
          "(saturated from the lowest load on?)");
    }
  }
  if (d.g.size() < 3) {
    throw std::invalid_argument("only " + std::to_string(d.g.size()) +
                                " point(s) lie below the saturation of G2: need at least 3");
  }
  return d;
}

// Cross-validation of the candidate models, and the model: the one asked for, or with auto the
// fewest parameters within the tolerance of the best.
void ChooseModel(const FitData& data, const CalibrationOptions& options, Calibration* cal) {
  std::vector<CalibrationModel> candidates =
      options.model == CalibrationModel::kAuto
          ? std::vector<CalibrationModel>{CalibrationModel::kLinear, CalibrationModel::kAffine,
                                          CalibrationModel::kPower, CalibrationModel::kMonotone}
          : std::vector<CalibrationModel>{options.model};
  double best = std::numeric_limits<double>::infinity();
  for (CalibrationModel m : candidates) {
    ModelScore s;
    s.model = m;
    try {
      s.cv_rmse =
          CrossValidate(data.d, m, options) * (options.cv_relative ? 1.0 : data.all.p_scale);
      if (!std::isfinite(s.cv_rmse)) throw std::invalid_argument("non-finite cross-validation");
      best = std::min(best, s.cv_rmse);
    } catch (const std::invalid_argument& e) {
      s.usable = false;
      s.reason = e.what();
    }
    cal->scores.push_back(s);
  }
  if (options.model == CalibrationModel::kAuto) {
    if (!std::isfinite(best)) {
      throw std::invalid_argument("no calibration model can be fitted to these points");
    }
    // Fewest parameters within the tolerance of the best (the candidates are in that order,
    // except that monotone's knots make it the most flexible).
    for (const ModelScore& s : cal->scores) {
      if (s.usable && s.cv_rmse <= best * (1.0 + kAutoTolerance)) {
        cal->model = s.model;
        break;
      }
    }
  } else {
    cal->model = options.model;
  }
}

// Residuals, R^2, RMSE and scatter of the fit on the valid range; returns the plain (unweighted)
// sum of squared residuals, scaled.
double FitResiduals(const Scaled& d, const ScaledFit& fit, double p_scale, Calibration* cal) {
  double ss_res = 0, ss_tot = 0, sw = 0, mean_p = 0, ss_plain = 0;
  for (size_t i = 0; i < d.g.size(); ++i) {
    mean_p += d.w[i] * d.p[i];
    sw += d.w[i];
  }
  mean_p /= sw;
  for (size_t i = 0; i < d.g.size(); ++i) {
    const double r = d.p[i] - fit.Curve(d.g[i]);
    ss_res += d.w[i] * r * r;
    ss_plain += r * r;
    ss_tot += d.w[i] * (d.p[i] - mean_p) * (d.p[i] - mean_p);
  }
  cal->r_squared = ss_tot > 0 ? 1.0 - ss_res / ss_tot : 1.0;
  cal->rmse = std::sqrt(ss_plain / d.g.size()) * p_scale;
  const int dof = fit.dof;
  cal->scatter_sigma = dof > 0 ? std::sqrt(ss_plain / dof) * p_scale : 0.0;
  return ss_plain;
}

// Per-bin RMS residuals, corrected for the fitted parameters like scatter_sigma, as a grid over
// G^2 (each point the median of it and its neighbours); none with fewer than 2 points. Needs
// residual degrees of freedom.
void ScatterByLoad(const FitData& data, const ScaledFit& fit, Calibration* cal) {
  const Scaled& all = data.all;
  const std::vector<std::vector<int>>& bins = data.bins.members;
  const double gs = all.g_scale, ps = all.p_scale;
  const double dof_factor = static_cast<double>(data.d.g.size()) / fit.dof;
  std::vector<double> bg, bs;
  for (size_t b = 0; b <= data.bins.last_kept; ++b) {
    double sum = 0, g = 0;
    for (int i : bins[b]) {
      const double r = all.p[i] - fit.Curve(all.g[i]);
      sum += r * r;
      g += all.g[i] / bins[b].size();
    }
    bg.push_back(g * gs);
    bs.push_back(std::sqrt(sum / bins[b].size() * dof_factor) * ps);
  }
  std::vector<int> order(bg.size());
  std::iota(order.begin(), order.end(), 0);
  std::sort(order.begin(), order.end(), [&](int x, int y) { return bg[x] < bg[y]; });
  if (order.size() < 2) return;
  for (size_t k = 0; k < order.size(); ++k) {
    if (!cal->scatter_grid_g2.empty() && bg[order[k]] <= cal->scatter_grid_g2.back()) continue;
    std::vector<double> near;
    for (size_t m = (k == 0 ? 0 : k - 1); m <= std::min(k + 1, order.size() - 1); ++m) {
      near.push_back(bs[order[m]]);
    }
    std::sort(near.begin(), near.end());
    cal->scatter_grid_g2.push_back(bg[order[k]]);
    cal->scatter_grid.push_back(near[near.size() / 2]);
  }
  if (cal->scatter_grid_g2.size() < 2) {
    cal->scatter_grid_g2.clear();
    cal->scatter_grid.clear();
  }
}

// The parameters with covariance and t intervals (parametric models), or the knots (monotone).
void FitParameters(const FitData& data,
                   const ScaledFit& fit,
                   const CalibrationOptions& options,
                   Calibration* cal) {
  const Scaled& d = data.d;
  const double gs = data.all.g_scale, ps = data.all.p_scale;
  const int dof = fit.dof;
  const double alpha = 1.0 - options.confidence;
  std::vector<std::string> names = {"a", "b"};
  Eigen::VectorXd value;
  Eigen::MatrixXd jac;
  Eigen::MatrixXd cov;
  if (cal->model != CalibrationModel::kMonotone) {
    Unscale(fit, gs, ps, &value, &jac);
    // Reduced chi-square scales the covariance unless sigmas were given (then chi2/dof tests it).
    const double s2 = d.weighted ? 1.0 / data.mean_w : (dof > 0 ? fit.chi2 / dof : 0.0);
    // With sigmas, weights were divided by mean_w: undo that so that sigma is absolute.
    cov = jac * (fit.covariance * s2) * jac.transpose();
    const double t = dof > 0 ? StudentTQuantile(1.0 - alpha / 2.0, dof) : 0.0;
    for (int k = 0; k < value.size(); ++k) {
      CalibrationParameter p;
      p.name = names[k];
      p.value = value(k);
      if (dof > 0) {
        p.standard_error = std::sqrt(std::max(0.0, cov(k, k)));
        p.ci_low = p.value - t * *p.standard_error;
        p.ci_high = p.value + t * *p.standard_error;
      }
      cal->parameters.push_back(p);
    }
    cal->covariance.assign(value.size(), std::vector<double>(value.size()));
    for (int a = 0; a < value.size(); ++a) {
      for (int b = 0; b < value.size(); ++b) cal->covariance[a][b] = cov(a, b);
    }
    if (d.weighted && dof > 0) {
      const double chi2_per_dof = fit.chi2 * data.mean_w / dof;
      if (chi2_per_dof > 3.0) {
        cal->warnings.push_back("chi-square per degree of freedom " + FormatValue(chi2_per_dof) +
                                ": the given sigmas understate the scatter");
      }
    }
  } else {
    for (size_t k = 0; k < fit.knot_g.size(); ++k) {
      cal->knot_g2.push_back(fit.knot_g[k] * gs);
      cal->knot_pressure.push_back(fit.knot_p[k] * ps);
      cal->knot_slope.push_back(fit.knot_d[k] * ps / gs);
    }
    if (fit.knot_g.size() == 1) {
      cal->warnings.push_back("the monotone model is flat: P does not rise with G2 in these data");
    }
  }
}

// Bootstrap resamples of the valid range: the parameters' percentile intervals and the curve's
// sigma over a grid of G^2.
void BootstrapIntervals(const FitData& data,
                        const ScaledFit& fit,
                        const CalibrationOptions& options,
                        Calibration* cal) {
  const Scaled& d = data.d;
  const double gs = data.all.g_scale, ps = data.all.p_scale;
  const double alpha = 1.0 - options.confidence;
  cal->sigma_grid_g2 = SigmaGrid(cal->g2_min, cal->g2_max);
  std::mt19937_64 rng(options.seed);
  std::uniform_int_distribution<int> pick(0, static_cast<int>(d.g.size()) - 1);
  std::vector<std::vector<double>> params(fit.theta.size());
  std::vector<std::vector<double>> curves(cal->sigma_grid_g2.size());
  int failed = 0;
  for (int b = 0; b < options.bootstrap; ++b) {
    std::vector<int> idx(d.g.size());
    for (int& i : idx) i = pick(rng);
    try {
      const ScaledFit bf = FitModel(Subset(d, idx), cal->model, options);
      if (cal->model != CalibrationModel::kMonotone) {
        Eigen::VectorXd v;
        Eigen::MatrixXd j;
        Unscale(bf, gs, ps, &v, &j);
        for (int k = 0; k < v.size(); ++k) params[k].push_back(v(k));
      }
      for (size_t k = 0; k < curves.size(); ++k) {
        curves[k].push_back(bf.Curve(cal->sigma_grid_g2[k] / gs) * ps);
      }
    } catch (const std::invalid_argument&) {
      ++failed;  // a resample with too few distinct G^2
    }
  }
  if (failed > options.bootstrap / 10) {
    cal->warnings.push_back(std::to_string(failed) + " of " + std::to_string(options.bootstrap) +
                            " bootstrap resamples could not be fitted");
  }
  if (curves[0].size() >= 2) {
    for (size_t k = 0; k < params.size() && k < cal->parameters.size(); ++k) {
      cal->parameters[k].bootstrap_low = Quantile(params[k], alpha / 2.0);
      cal->parameters[k].bootstrap_high = Quantile(params[k], 1.0 - alpha / 2.0);
    }
    for (auto& c : curves) {
      const double mean = std::accumulate(c.begin(), c.end(), 0.0) / c.size();
      double var = 0;
      for (double v : c) var += (v - mean) * (v - mean);
      cal->sigma_grid.push_back(std::sqrt(var / (c.size() - 1)));
    }
  } else {
    cal->sigma_grid_g2.clear();
  }
}

// The bins with the fitted model's relative error, and the data's summary.
void SummariseBins(const FitData& data, Calibration* cal) {
  const Scaled& all = data.all;
  const LoadBins& bins = data.bins;
  const double gs = all.g_scale, ps = all.p_scale;
  for (size_t b = 0; b < bins.members.size(); ++b) {
    BinSummary s;
    s.pressure = bins.p[b] * ps;
    s.g2 = bins.g[b] * gs;
    s.points = static_cast<int>(bins.members[b].size());
    s.kept = b <= bins.last_kept;
    s.relative_error = s.pressure > 0 ? (cal->Curve(s.g2) - s.pressure) / s.pressure : 0.0;
    cal->bins.push_back(s);
  }
  cal->data_summary = {
      {"points", all.g.size()},
      {"g2_range", {all.g.empty() ? 0.0 : gs * *std::min_element(all.g.begin(), all.g.end()), gs}},
      {"pressure_range", {ps * *std::min_element(all.p.begin(), all.p.end()), ps}},
      {"weighted", data.d.weighted}};
}

}  // namespace

Calibration FitCalibration(const std::vector<CalibrationPoint>& points,
                           const CalibrationOptions& options) {
  options.Check();
  CheckPoints(points);
  Calibration cal;
  cal.options = options;

  // Scaled data, load bins and the valid range (step 2 of the header).
  FitData data;
  data.all = ScalePoints(points, &data.mean_w);
  data.bins = BinByLoad(data.all, options);
  data.bins.last_kept = LastKeptBin(data.bins, options);
  data.d = KeptPoints(data, options, &cal);

  // Cross-validation and the model.
  ChooseModel(data, options, &cal);
  const ScaledFit fit = FitModel(data.d, cal.model, options);  // throws for an impossible model
  const Scaled& d = data.d;
  const double gs = data.all.g_scale;

  // Residuals, R^2, scatter.
  const double ss_plain = FitResiduals(d, fit, data.all.p_scale, &cal);
  const int dof = fit.dof;
  if (dof > 0) ScatterByLoad(data, fit, &cal);
  if (dof <= 0) {
    cal.warnings.push_back(
        "as many parameters as points: no residual degrees of freedom, so no "
        "scatter and no covariance intervals");
  }
  if (d.g.size() < 10) {
    cal.warnings.push_back("fewer than 10 points in the valid range: intervals are wide");
  }
  if (dof > 0 && ss_plain <= 1e-28 * d.g.size()) {
    cal.warnings.push_back("the points lie exactly on the curve: intervals collapse to zero");
  }

  FitParameters(data, fit, options, &cal);
  // Valid range.
  cal.g2_min = *std::min_element(d.g.begin(), d.g.end()) * gs;
  cal.g2_max = *std::max_element(d.g.begin(), d.g.end()) * gs;
  if (options.bootstrap > 0) BootstrapIntervals(data, fit, options, &cal);
  if (cal.model == CalibrationModel::kMonotone && cal.sigma_grid.empty()) {
    cal.warnings.push_back(
        "monotone model without bootstrap: pressure_sigma holds the point "
        "scatter only, not the curve's uncertainty");
  }
  SummariseBins(data, &cal);
  return cal;
}

double Calibration::Curve(double g2) const {
  switch (model) {
    case CalibrationModel::kLinear:
      return parameters[0].value * g2;
    case CalibrationModel::kAffine:
      return parameters[0].value * g2 + parameters[1].value;
    case CalibrationModel::kPower:
      return g2 > 0.0 ? parameters[0].value * std::pow(g2, parameters[1].value) : 0.0;
    default:
      break;
  }
  ScaledFit f;
  f.model = CalibrationModel::kMonotone;
  f.knot_g = knot_g2;
  f.knot_p = knot_pressure;
  f.knot_d = knot_slope;
  return f.Curve(g2);
}

const Calibration& Calibration::ForRadius(double radius) const {
  if (classes.empty()) return *this;
  const Calibration* best = &classes.front();
  double best_distance = std::numeric_limits<double>::infinity();
  for (const Calibration& c : classes) {
    const double d = std::fabs(std::log(radius / *c.radius_px));
    if (d < best_distance) {
      best_distance = d;
      best = &c;
    }
  }
  return *best;
}

Calibration CalibrationClasses(std::vector<Calibration> curves, nlohmann::json data_summary) {
  if (curves.empty()) throw std::invalid_argument("CalibrationClasses: no curves");
  for (const Calibration& c : curves) {
    if (!c.radius_px || !(*c.radius_px > 0)) {
      throw std::invalid_argument("CalibrationClasses: every curve needs its radius_px");
    }
    if (!c.classes.empty()) throw std::invalid_argument("CalibrationClasses: nested classes");
  }
  std::sort(curves.begin(), curves.end(),
            [](const Calibration& a, const Calibration& b) { return *a.radius_px < *b.radius_px; });
  for (size_t i = 1; i < curves.size(); ++i) {
    if (*curves[i].radius_px == *curves[i - 1].radius_px) {
      throw std::invalid_argument("CalibrationClasses: two curves for radius " +
                                  FormatValue(*curves[i].radius_px) + " px");
    }
  }
  Calibration set;
  for (const Calibration& c : curves) {
    if (c.g2_operator != curves.front().g2_operator) {
      throw std::invalid_argument(
          "CalibrationClasses: the curves were fitted to G2 of different "
          "operators");
    }
  }
  set.classes = std::move(curves);
  set.options = set.classes.front().options;
  set.g2_operator = set.classes.front().g2_operator;
  set.data_summary = std::move(data_summary);
  return set;
}

Prediction Calibration::Predict(double g2, std::optional<double> radius) const {
  if (!classes.empty()) {
    if (!radius) {
      throw std::invalid_argument(
          "Calibration::Predict: this calibration has one curve per grain radius; give the "
          "radius");
    }
    return ForRadius(*radius).Predict(g2);
  }
  Prediction p;
  // A relative margin so that the range's own end points are inside it after a JSON round trip.
  const double margin = 1e-12 * std::max(std::fabs(g2_min), std::fabs(g2_max));
  if (!std::isfinite(g2) || g2 < g2_min - margin || g2 > g2_max + margin) {
    p.out_of_range = true;
    return p;
  }
  p.pressure = Curve(g2);
  double curve_var = -1.0;
  if (model != CalibrationModel::kMonotone && covariance.size() == parameters.size() &&
      parameters[0].standard_error) {
    std::vector<double> grad;
    if (model == CalibrationModel::kLinear) grad = {g2};
    if (model == CalibrationModel::kAffine) grad = {g2, 1.0};
    if (model == CalibrationModel::kPower) {
      const double gb = g2 > 0.0 ? std::pow(g2, parameters[1].value) : 0.0;
      grad = {gb, g2 > 0.0 ? parameters[0].value * gb * std::log(g2) : 0.0};
    }
    curve_var = 0.0;
    for (size_t a = 0; a < grad.size(); ++a) {
      for (size_t b = 0; b < grad.size(); ++b) curve_var += grad[a] * covariance[a][b] * grad[b];
    }
    curve_var = std::max(0.0, curve_var);
  } else if (!sigma_grid.empty()) {
    const double s = Interpolate(sigma_grid_g2, sigma_grid, g2);
    curve_var = s * s;
  }
  if (curve_var >= 0.0) p.curve_sigma = std::sqrt(curve_var);
  const double scatter =
      scatter_grid.empty() ? scatter_sigma : Interpolate(scatter_grid_g2, scatter_grid, g2);
  p.sigma = std::sqrt(std::max(0.0, curve_var) + scatter * scatter);
  return p;
}

nlohmann::json CalibrationToJson(const Calibration& c) {
  nlohmann::json j;
  j["schema"] = kSchema;
  if (!c.classes.empty()) {
    j["classes"] = nlohmann::json::array();
    for (const Calibration& k : c.classes) j["classes"].push_back(CalibrationToJson(k));
    j["data"] = c.data_summary.is_null() ? nlohmann::json::object() : c.data_summary;
    return j;
  }
  if (c.radius_px) j["radius_px"] = *c.radius_px;
  if (c.g2_operator) j["g2_operator"] = ToString(*c.g2_operator);
  j["model"] = ToString(c.model);
  j["units"] = {{"g2", c.options.g2_unit},
                {"pressure", c.options.pressure_unit},
                {"energy", "(" + c.options.pressure_unit + ")^2"}};
  j["parameters"] = nlohmann::json::array();
  for (const CalibrationParameter& p : c.parameters) {
    nlohmann::json pj{{"name", p.name}, {"value", p.value}};
    if (p.standard_error) pj["standard_error"] = *p.standard_error;
    if (p.ci_low) pj["ci"] = {*p.ci_low, *p.ci_high};
    if (p.bootstrap_low) pj["bootstrap_ci"] = {*p.bootstrap_low, *p.bootstrap_high};
    j["parameters"].push_back(pj);
  }
  if (!c.covariance.empty()) j["covariance"] = c.covariance;
  if (!c.knot_g2.empty()) {
    j["knots"] = {{"g2", c.knot_g2}, {"pressure", c.knot_pressure}, {"slope", c.knot_slope}};
  }
  if (!c.sigma_grid.empty()) j["curve_sigma"] = {{"g2", c.sigma_grid_g2}, {"sigma", c.sigma_grid}};
  j["scatter_sigma"] = c.scatter_sigma;
  if (!c.scatter_grid.empty()) {
    j["scatter_by_load"] = {{"g2", c.scatter_grid_g2}, {"sigma", c.scatter_grid}};
  }
  j["valid_range"] = {{"g2_min", c.g2_min}, {"g2_max", c.g2_max}};
  j["saturation_detected"] = c.saturation_detected;
  j["fit"] = {{"r_squared", c.r_squared},
              {"rmse", c.rmse},
              {"points_used", c.points_used},
              {"points_excluded", c.points_excluded}};
  j["model_scores"] = nlohmann::json::array();
  for (const ModelScore& s : c.scores) {
    nlohmann::json sj{{"model", ToString(s.model)}, {"usable", s.usable}};
    if (s.usable) sj["cv_rmse"] = s.cv_rmse;
    if (!s.reason.empty()) sj["reason"] = s.reason;
    j["model_scores"].push_back(sj);
  }
  j["bins"] = nlohmann::json::array();
  for (const BinSummary& b : c.bins) {
    j["bins"].push_back({{"pressure", b.pressure},
                         {"g2", b.g2},
                         {"points", b.points},
                         {"kept", b.kept},
                         {"relative_error", b.relative_error}});
  }
  j["warnings"] = c.warnings;
  j["options"] = CalibrationOptionsToJson(c.options);
  j["data"] = c.data_summary.is_null() ? nlohmann::json::object() : c.data_summary;
  return j;
}

namespace {

// A file of size classes: each a calibration of its own with its radius_px.
Calibration ClassesFromJson(const nlohmann::json& classes,
                            JsonObjectReader& r,
                            const std::string& source) {
  if (!classes.is_array() || classes.empty()) {
    ThrowJsonError(source, "/classes", "must be a non-empty array of calibrations");
  }
  std::vector<Calibration> curves;
  for (size_t i = 0; i < classes.size(); ++i) {
    const std::string where = source + " (/classes/" + std::to_string(i) + ")";
    Calibration k = CalibrationFromJson(classes[i], where);
    if (!k.radius_px) ThrowJsonError(where, "/radius_px", "required in a class");
    if (!k.classes.empty()) ThrowJsonError(where, "/classes", "classes may not nest");
    curves.push_back(std::move(k));
  }
  nlohmann::json data = nlohmann::json::object();
  if (const auto* d = r.Get("data")) data = *d;
  r.Finish();
  try {
    return CalibrationClasses(std::move(curves), data);
  } catch (const std::invalid_argument& e) {
    ThrowJsonError(source, "/classes", e.what());
  }
}

// The gradient operator G^2 was measured with: "g2_operator", or in a file from before it, the
// G2Options of its data.
void ReadG2Operator(const nlohmann::json& json,
                    JsonObjectReader& r,
                    const std::string& source,
                    Calibration* c) {
  if (r.Get("g2_operator")) {
    c->g2_operator = GradientOperatorFromString(
        r.Choice("g2_operator", "", {"four_direction", "central", "sobel", "scharr"}));
  } else if (json.contains("data") && json["data"].is_object() &&
             json["data"].contains("g2_options") && json["data"]["g2_options"].is_object()) {
    // A file from before "g2_operator": the G2Options it was measured with name the operator.
    const nlohmann::json& g2 = json["data"]["g2_options"];
    if (g2.contains("gradient_operator") && g2["gradient_operator"].is_string()) {
      try {
        c->g2_operator = GradientOperatorFromString(g2["gradient_operator"].get<std::string>());
      } catch (const std::invalid_argument& e) {
        ThrowJsonError(source, "/data/g2_options/gradient_operator", e.what());
      }
    }
  }
}

// The parameters, as many as the model has (returned).
size_t ReadParameters(JsonObjectReader& r, const std::string& source, Calibration* c) {
  const auto& params = r.Required("parameters");
  if (!params.is_array()) ThrowJsonError(source, "/parameters", "must be an array");
  for (size_t i = 0; i < params.size(); ++i) {
    JsonObjectReader p(params[i], "/parameters/" + std::to_string(i), source);
    CalibrationParameter cp;
    cp.name = p.RequiredString("name");
    cp.value = p.RequiredNumber("value", Bounds::Any());
    cp.standard_error = p.OptionalNumber("standard_error", Bounds::AtLeast(0.0));
    const std::vector<double> ci = p.Numbers("ci", {}, Bounds::Any(), 0, 2);
    if (ci.size() == 2) {
      cp.ci_low = ci[0];
      cp.ci_high = ci[1];
    }
    const std::vector<double> bci = p.Numbers("bootstrap_ci", {}, Bounds::Any(), 0, 2);
    if (bci.size() == 2) {
      cp.bootstrap_low = bci[0];
      cp.bootstrap_high = bci[1];
    }
    p.Finish();
    c->parameters.push_back(cp);
  }
  const size_t want = c->model == CalibrationModel::kLinear     ? 1
                      : c->model == CalibrationModel::kMonotone ? 0
                                                                : 2;
  if (c->parameters.size() != want) {
    ThrowJsonError(source, "/parameters",
                   "the " + ToString(c->model) + " model has " + std::to_string(want) +
                       " parameter(s), the file gives " + std::to_string(c->parameters.size()));
  }
  return want;
}

// The parameters' covariance, when given: `want` x `want` numbers.
void ReadCovariance(JsonObjectReader& r, const std::string& source, size_t want, Calibration* c) {
  const auto* cov = r.Get("covariance");
  if (!cov) return;
  if (!cov->is_array() || cov->size() != want) {
    ThrowJsonError(source, "/covariance",
                   "must be a " + std::to_string(want) + " x " + std::to_string(want) + " array");
  }
  for (size_t a = 0; a < want; ++a) {
    if (!(*cov)[a].is_array() || (*cov)[a].size() != want) {
      ThrowJsonError(source, "/covariance/" + std::to_string(a),
                     "must be an array of " + std::to_string(want) + " numbers");
    }
    std::vector<double> row;
    for (const auto& v : (*cov)[a]) {
      if (!v.is_number()) {
        ThrowJsonError(source, "/covariance/" + std::to_string(a), "must hold numbers");
      }
      row.push_back(v.get<double>());
    }
    c->covariance.push_back(row);
  }
}

// The monotone model's knots: G^2 increasing, P non-decreasing.
void ReadKnots(JsonObjectReader& r, const std::string& source, Calibration* c) {
  if (auto k = r.Object("knots")) {
    c->knot_g2 = k->Numbers("g2", {}, Bounds::Any(), 1, 100000);
    c->knot_pressure = k->Numbers("pressure", {}, Bounds::Any(), 1, 100000);
    c->knot_slope = k->Numbers("slope", {}, Bounds::AtLeast(0.0), 1, 100000);
    k->Finish();
    if (c->knot_pressure.size() != c->knot_g2.size() || c->knot_slope.size() != c->knot_g2.size()) {
      ThrowJsonError(source, "/knots", "g2, pressure and slope must have the same length");
    }
    for (size_t i = 1; i < c->knot_g2.size(); ++i) {
      if (!(c->knot_g2[i] > c->knot_g2[i - 1]) || c->knot_pressure[i] < c->knot_pressure[i - 1]) {
        ThrowJsonError(source, "/knots/g2/" + std::to_string(i),
                       "knots must have G2 increasing and P non-decreasing");
      }
    }
  }
  if (c->model == CalibrationModel::kMonotone && c->knot_g2.empty()) {
    ThrowJsonError(source, "/knots", "the monotone model needs its knots");
  }
}

// The curve's sigma over G^2, the point scatter and its grid by load.
void ReadSigmas(JsonObjectReader& r, const std::string& source, Calibration* c) {
  if (auto s = r.Object("curve_sigma")) {
    c->sigma_grid_g2 = s->Numbers("g2", {}, Bounds::Any(), 2, 100000);
    c->sigma_grid = s->Numbers("sigma", {}, Bounds::AtLeast(0.0), 2, 100000);
    s->Finish();
    if (c->sigma_grid.size() != c->sigma_grid_g2.size()) {
      ThrowJsonError(source, "/curve_sigma", "g2 and sigma must have the same length");
    }
  }
  c->scatter_sigma = r.Number("scatter_sigma", 0.0, Bounds::AtLeast(0.0));
  if (auto s = r.Object("scatter_by_load")) {
    c->scatter_grid_g2 = s->Numbers("g2", {}, Bounds::Any(), 2, 100000);
    c->scatter_grid = s->Numbers("sigma", {}, Bounds::AtLeast(0.0), 2, 100000);
    s->Finish();
    if (c->scatter_grid.size() != c->scatter_grid_g2.size()) {
      ThrowJsonError(source, "/scatter_by_load", "g2 and sigma must have the same length");
    }
    for (size_t i = 1; i < c->scatter_grid_g2.size(); ++i) {
      if (!(c->scatter_grid_g2[i] > c->scatter_grid_g2[i - 1])) {
        ThrowJsonError(source, "/scatter_by_load/g2/" + std::to_string(i), "must increase");
      }
    }
  }
}

// The valid range (required), the saturation flag and the fit's figures.
void ReadRangeAndFit(JsonObjectReader& r, const std::string& source, Calibration* c) {
  {
    auto v = r.Object("valid_range");
    if (!v) ThrowJsonError(source, "/valid_range", "required: {\"g2_min\": ..., \"g2_max\": ...}");
    c->g2_min = v->RequiredNumber("g2_min", Bounds::AtLeast(0.0));
    c->g2_max = v->RequiredNumber("g2_max", Bounds::AtLeast(0.0));
    v->Finish();
    if (c->g2_max < c->g2_min) {
      ThrowJsonError(source, "/valid_range/g2_max",
                     FormatValue(c->g2_max) + ": must be >= g2_min = " + FormatValue(c->g2_min));
    }
  }
  c->saturation_detected = r.Bool("saturation_detected", false);
  if (auto f = r.Object("fit")) {
    c->r_squared = f->Number("r_squared", 0.0, Bounds::Any());
    c->rmse = f->Number("rmse", 0.0, Bounds::AtLeast(0.0));
    c->points_used = f->Integer("points_used", 0, 0, std::numeric_limits<int>::max());
    c->points_excluded = f->Integer("points_excluded", 0, 0, std::numeric_limits<int>::max());
    f->Finish();
  }
}

}  // namespace

Calibration CalibrationFromJson(const nlohmann::json& json, const std::string& source) {
  JsonObjectReader r(json, "", source);
  const std::string schema = r.RequiredString("schema");
  if (schema != kSchema) {
    ThrowJsonError(source, "/schema", "\"" + schema + "\": expected \"" + kSchema + "\"");
  }
  if (const nlohmann::json* classes = r.Get("classes")) return ClassesFromJson(*classes, r, source);
  Calibration c;
  c.radius_px = r.OptionalNumber("radius_px", Bounds::Positive());
  ReadG2Operator(json, r, source, &c);
  c.model = CalibrationModelFromString(
      r.Choice("model", "linear", {"linear", "affine", "power", "monotone"}));
  if (auto o = r.Object("options")) c.options = ReadCalibrationOptions(*o);
  if (auto u = r.Object("units")) {
    c.options.g2_unit = u->String("g2", c.options.g2_unit);
    c.options.pressure_unit = u->String("pressure", c.options.pressure_unit);
    u->String("energy", "");
    u->Finish();
  }
  const size_t want = ReadParameters(r, source, &c);
  ReadCovariance(r, source, want, &c);
  ReadKnots(r, source, &c);
  ReadSigmas(r, source, &c);
  ReadRangeAndFit(r, source, &c);
  // Informational: kept as written.
  r.Get("model_scores");
  r.Get("bins");
  if (const auto* w = r.Get("warnings")) {
    for (const auto& s : *w) {
      if (s.is_string()) c.warnings.push_back(s.get<std::string>());
    }
  }
  if (const auto* d = r.Get("data")) c.data_summary = *d;
  r.Finish();
  return c;
}

std::string G2OperatorMismatch(const Calibration& calibration,
                               std::optional<GradientOperator> g2_operator) {
  if (!g2_operator) return "";
  std::vector<const Calibration*> curves;
  if (calibration.classes.empty()) curves.push_back(&calibration);
  for (const Calibration& k : calibration.classes) curves.push_back(&k);
  for (const Calibration* k : curves) {
    if (!k->g2_operator || *k->g2_operator == *g2_operator) continue;
    const std::string fitted = ToString(*k->g2_operator), measured = ToString(*g2_operator);
    return "the calibration was fitted to G2 of the " + fitted +
           " operator, this G2 was measured with " + measured +
           ": measure with \"g2\": "
           "{\"gradient_operator\": \"" +
           fitted + "\"} or calibrate with " + measured;
  }
  return "";
}

int ApplyCalibration(const Calibration& calibration,
                     std::optional<GradientOperator> g2_operator,
                     std::vector<GrainRecord>* grains) {
  const std::string mismatch = G2OperatorMismatch(calibration, g2_operator);
  if (!mismatch.empty()) throw std::invalid_argument("ApplyCalibration: " + mismatch);
  int out = 0;
  for (GrainRecord& g : *grains) {
    if (!g.g2) continue;
    const Prediction p = calibration.ForRadius(g.radius_px).Predict(*g.g2);
    g.out_of_range = p.out_of_range;
    g.pressure = p.pressure;
    g.pressure_sigma = p.sigma;
    g.energy = p.pressure ? std::optional<double>(*p.pressure * *p.pressure) : std::nullopt;
    out += p.out_of_range;
  }
  return out;
}

}  // namespace fringe
