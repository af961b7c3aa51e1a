// A self-contained HTML report: one file, no network. Images are embedded as data: URIs (PNG or
// SVG), styles inline. A small script marks, once the page has loaded, how many images the
// browser decoded (<p id="image-check">images loaded N of M</p>), so a headless browser can
// check that the report renders.
#ifndef FRINGE_PIPELINE_HTML_REPORT_H_
#define FRINGE_PIPELINE_HTML_REPORT_H_

#include <string>
#include <vector>

namespace fringe {

class HtmlReport {
 public:
  explicit HtmlReport(std::string title);

  void Heading(const std::string& text);    // <h2>
  void Paragraph(const std::string& text);  // escaped
  // A table; the first row is the header. Cells are escaped.
  void Table(const std::vector<std::vector<std::string>>& rows);
  // An image file (.png or .svg) embedded with a caption; a missing file becomes a warning line.
  void Image(const std::string& path, const std::string& caption, int width_px = 0);
  void Preformatted(const std::string& text);  // <pre>, escaped (options JSON, logs)
  void Warnings(const std::vector<std::string>& warnings);

  std::string Html() const;
  void Write(const std::string& path) const;  // atomically

  static std::string Escape(const std::string& text);
  static std::string Base64(const std::string& bytes);

 private:
  std::string title_;
  std::string body_;
};

}  // namespace fringe

#endif  // FRINGE_PIPELINE_HTML_REPORT_H_
