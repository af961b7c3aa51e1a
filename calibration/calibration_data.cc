#include "calibration/calibration_data.h"

#include <cmath>
#include <filesystem>
#include <limits>
#include <stdexcept>

#include "imaging/image_io.h"
#include "util/atomic_file.h"
#include "util/csv_table.h"
#include "util/json_reader.h"
#include "util/option_util.h"

namespace fringe {
namespace {

constexpr char kImagesSchema[] = "fringe.calibration_images/1";
constexpr double kPi = 3.14159265358979323846;

std::string Resolve(const std::string& base_dir, const std::string& reference) {
  if (reference.empty() || base_dir.empty() || reference[0] == '/') return reference;
  return (std::filesystem::path(base_dir) / reference).string();
}

std::vector<CalibrationPoint> PointsFromTable(const CsvTable& t) {
  const std::string& source = t.source();
  const int g = t.RequiredColumn("g2");
  const int p = t.RequiredColumn("pressure");
  const int s = t.Column("sigma");
  std::vector<CalibrationPoint> points;
  for (size_t r = 0; r < t.rows(); ++r) {
    CalibrationPoint c;
    c.g2 = t.Number(r, g);
    c.pressure = t.Number(r, p);
    if (c.g2 < 0.0) t.Fail(r, g, "must be >= 0");
    if (c.pressure < 0.0) t.Fail(r, p, "must be >= 0");
    if (s >= 0) {
      c.sigma = t.OptionalNumber(r, s);
      if (c.sigma && *c.sigma <= 0.0) t.Fail(r, s, "must be > 0");
    }
    c.row = t.Where(r);
    points.push_back(c);
  }
  if (points.empty()) throw std::runtime_error(source + ": no data rows");
  return points;
}

}  // namespace

std::vector<CalibrationPoint> CalibrationPointsFromCsv(const std::string& text,
                                                       const std::string& source) {
  return PointsFromTable(CsvTable::Parse(text, source));
}

std::vector<CalibrationPoint> LoadCalibrationPairs(const std::string& path) {
  return PointsFromTable(CsvTable::Load(path));
}

double DiametralPressureNPerM(double force_N, double radius_px, double px_per_mm) {
  const double radius_m = radius_px / px_per_mm * 1e-3;
  return force_N / (kPi * radius_m);
}

CalibrationImageSet CalibrationImageSetFromJson(const nlohmann::json& json,
                                                const std::string& source,
                                                const std::string& base_dir) {
  JsonObjectReader r(json, "", source);
  const std::string schema = r.RequiredString("schema");
  if (schema != kImagesSchema) {
    ThrowJsonError(source, "/schema", "\"" + schema + "\": expected \"" + kImagesSchema + "\"");
  }
  CalibrationImageSet set;
  set.source = source;
  set.px_per_mm = r.RequiredNumber("px_per_mm", Bounds::Positive());
  const nlohmann::json& images = r.Required("images");
  if (!images.is_array() || images.empty()) {
    ThrowJsonError(source, "/images", "must be a non-empty array of images");
  }
  for (size_t i = 0; i < images.size(); ++i) {
    const std::string ip = "/images/" + std::to_string(i);
    JsonObjectReader ir(images[i], ip, source);
    CalibrationImage image;
    image.polarized = Resolve(base_dir, ir.RequiredString("polarized"));
    image.white = Resolve(base_dir, ir.String("white", ""));
    const nlohmann::json& grains = ir.Required("grains");
    if (!grains.is_array() || grains.empty()) {
      ThrowJsonError(source, ip + "/grains", "must be a non-empty array of loaded grains");
    }
    for (size_t k = 0; k < grains.size(); ++k) {
      const std::string gp = ip + "/grains/" + std::to_string(k);
      JsonObjectReader gr(grains[k], gp, source);
      CalibrationGrain g;
      g.pointer = gp;
      g.x_px = gr.OptionalNumber("x", Bounds::Any());
      g.y_px = gr.OptionalNumber("y", Bounds::Any());
      g.radius_px = gr.OptionalNumber("radius", Bounds::Positive());
      g.force_N = gr.OptionalNumber("force_N", Bounds::AtLeast(0.0));
      g.pressure_N_per_m = gr.OptionalNumber("pressure", Bounds::AtLeast(0.0));
      gr.Finish();
      if (g.force_N.has_value() == g.pressure_N_per_m.has_value()) {
        ThrowJsonError(source, gp, "give the load as exactly one of force_N or pressure");
      }
      if (g.x_px.has_value() != g.y_px.has_value()) {
        ThrowJsonError(source, gp, "give both x and y, or neither");
      }
      if ((!g.x_px || !g.radius_px) && image.white.empty()) {
        ThrowJsonError(source, gp,
                       "x, y and radius are needed when the image has no \"white\" image to "
                       "detect them from");
      }
      if (!g.x_px && grains.size() > 1) {
        ThrowJsonError(source, gp, "with several grains in one image each needs its x and y");
      }
      image.grains.push_back(g);
    }
    ir.Finish();
    set.images.push_back(std::move(image));
  }
  r.Finish();
  return set;
}

CalibrationImageSet LoadCalibrationImageSet(const std::string& path) {
  return CalibrationImageSetFromJson(LoadJsonFile(path), path,
                                     std::filesystem::path(path).parent_path().string());
}

std::vector<CalibrationPoint> MeasureCalibrationImages(const CalibrationImageSet& set,
                                                       const StepOptions& options,
                                                       int* saturated) {
  std::vector<CalibrationPoint> points;
  int n_saturated = 0;
  for (const CalibrationImage& image : set.images) {
    StepImages step;
    step.polarized = ReadImage(image.polarized);
    std::vector<GrainRecord> detected;
    bool need_detection = false;
    for (const CalibrationGrain& g : image.grains) need_detection |= !g.x_px || !g.radius_px;
    if (need_detection) {
      StepImages white_only;
      white_only.white = ReadImage(image.white);
      if (white_only.white.size() != step.polarized.size()) {
        throw std::runtime_error(image.white + " and " + image.polarized + " differ in size");
      }
      detected = DetectStep(white_only, options).grains;
      if (detected.empty()) throw std::runtime_error(image.white + ": no grain detected");
    }
    std::vector<GrainRecord> positions;
    for (const CalibrationGrain& g : image.grains) {
      GrainRecord rec;
      rec.id = static_cast<int>(positions.size());
      const double cx = g.x_px ? *g.x_px : 0.5 * (step.polarized.cols - 1);
      const double cy = g.y_px ? *g.y_px : 0.5 * (step.polarized.rows - 1);
      if (need_detection && (!g.x_px || !g.radius_px)) {
        size_t best = 0;
        double best_d = std::numeric_limits<double>::infinity();
        for (size_t i = 0; i < detected.size(); ++i) {
          const double d = std::hypot(detected[i].x_px - cx, detected[i].y_px - cy);
          if (d < best_d) {
            best_d = d;
            best = i;
          }
        }
        if (g.x_px && best_d > detected[best].radius_px) {
          throw std::runtime_error(set.source + ": " + g.pointer + ": no grain detected in " +
                                   image.white + " within a radius of (" + FormatValue(cx) + ", " +
                                   FormatValue(cy) + ")");
        }
        rec.x_px = g.x_px ? *g.x_px : detected[best].x_px;
        rec.y_px = g.y_px ? *g.y_px : detected[best].y_px;
        rec.radius_px = g.radius_px ? *g.radius_px : detected[best].radius_px;
      } else {
        rec.x_px = cx;
        rec.y_px = cy;
        rec.radius_px = *g.radius_px;
      }
      positions.push_back(rec);
    }
    const StepResult r = DetectStep(step, options, &positions);
    for (size_t k = 0; k < image.grains.size(); ++k) {
      const CalibrationGrain& g = image.grains[k];
      const GrainRecord& m = r.grains[k];
      if (!m.g2) {
        throw std::runtime_error(set.source + ": " + g.pointer + ": G2 could not be measured in " +
                                 image.polarized + " (grain outside the image?)");
      }
      CalibrationPoint p;
      p.g2 = std::max(0.0, *m.g2);
      p.pressure = g.pressure_N_per_m
                       ? *g.pressure_N_per_m
                       : DiametralPressureNPerM(*g.force_N, m.radius_px, set.px_per_mm);
      p.row = set.source + ": " + g.pointer + " (" + image.polarized + ")";
      n_saturated += m.saturated;
      points.push_back(p);
    }
  }
  if (saturated != nullptr) *saturated = n_saturated;
  return points;
}

}  // namespace fringe
