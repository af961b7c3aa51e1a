#include "pipeline/html_report.h"

#include <filesystem>

#include "util/atomic_file.h"

namespace fringe {

HtmlReport::HtmlReport(std::string title) : title_(std::move(title)) {}

std::string HtmlReport::Escape(const std::string& text) {
  std::string out;
  out.reserve(text.size());
  for (char c : text) {
    switch (c) {
      case '&':
        out += "&amp;";
        break;
      case '<':
        out += "&lt;";
        break;
      case '>':
        out += "&gt;";
        break;
      case '"':
        out += "&quot;";
        break;
      default:
        out += c;
    }
  }
  return out;
}

std::string HtmlReport::Base64(const std::string& bytes) {
  static const char kTable[] = "ABCDEFGHIJKLMNOPQRSTUVWXYZabcdefghijklmnopqrstuvwxyz0123456789+/";
  std::string out;
  out.reserve((bytes.size() + 2) / 3 * 4);
  size_t i = 0;
  for (; i + 2 < bytes.size(); i += 3) {
    const unsigned v = (static_cast<unsigned char>(bytes[i]) << 16) |
                       (static_cast<unsigned char>(bytes[i + 1]) << 8) |
                       static_cast<unsigned char>(bytes[i + 2]);
    out += kTable[(v >> 18) & 63];
    out += kTable[(v >> 12) & 63];
    out += kTable[(v >> 6) & 63];
    out += kTable[v & 63];
  }
  if (i < bytes.size()) {
    unsigned v = static_cast<unsigned char>(bytes[i]) << 16;
    if (i + 1 < bytes.size()) v |= static_cast<unsigned char>(bytes[i + 1]) << 8;
    out += kTable[(v >> 18) & 63];
    out += kTable[(v >> 12) & 63];
    out += i + 1 < bytes.size() ? kTable[(v >> 6) & 63] : '=';
    out += '=';
  }
  return out;
}

void HtmlReport::Heading(const std::string& text) { body_ += "<h2>" + Escape(text) + "</h2>\n"; }

void HtmlReport::Paragraph(const std::string& text) { body_ += "<p>" + Escape(text) + "</p>\n"; }

void HtmlReport::Table(const std::vector<std::vector<std::string>>& rows) {
  if (rows.empty()) return;
  body_ += "<table>\n";
  for (size_t r = 0; r < rows.size(); ++r) {
    body_ += "<tr>";
    for (const std::string& cell : rows[r]) {
      body_ += (r == 0 ? "<th>" : "<td>") + Escape(cell) + (r == 0 ? "</th>" : "</td>");
    }
    body_ += "</tr>\n";
  }
  body_ += "</table>\n";
}

void HtmlReport::Image(const std::string& path, const std::string& caption, int width_px) {
  std::string bytes;
  try {
    bytes = ReadFileToString(path);
  } catch (const std::exception&) {
    body_ += "<p class=\"warning\">missing image: " + Escape(path) + "</p>\n";
    return;
  }
  const std::string ext = std::filesystem::path(path).extension().string();
  const std::string mime = ext == ".svg"   ? "image/svg+xml"
                           : ext == ".jpg" ? "image/jpeg"
                                           : "image/png";
  body_ += "<figure><img class=\"report-image\" alt=\"" + Escape(caption) + "\"" +
           (width_px > 0 ? " width=\"" + std::to_string(width_px) + "\"" : std::string()) +
           " src=\"data:" + mime + ";base64," + Base64(bytes) + "\"><figcaption>" +
           Escape(caption) + "</figcaption></figure>\n";
}

void HtmlReport::Preformatted(const std::string& text) {
  body_ += "<pre>" + Escape(text) + "</pre>\n";
}

void HtmlReport::Warnings(const std::vector<std::string>& warnings) {
  if (warnings.empty()) {
    body_ += "<p>No warnings.</p>\n";
    return;
  }
  body_ += "<ul class=\"warning\">\n";
  for (const std::string& w : warnings) body_ += "<li>" + Escape(w) + "</li>\n";
  body_ += "</ul>\n";
}

std::string HtmlReport::Html() const {
  return "<!DOCTYPE html>\n<html lang=\"en\"><head><meta charset=\"utf-8\"><title>" +
         Escape(title_) +
         "</title>\n<style>body{font-family:sans-serif;max-width:1200px;margin:2em auto;"
         "color:#222}table{border-collapse:collapse;margin:1em 0}td,th{border:1px solid #bbb;"
         "padding:3px 8px;text-align:right}th{background:#eee}figure{display:inline-block;"
         "margin:0.5em}img{max-width:100%;border:1px solid #ddd}.warning{color:#a40}"
         "pre{background:#f6f6f6;padding:1em;overflow:auto;max-height:30em}</style></head>\n"
         "<body><h1>" +
         Escape(title_) + "</h1>\n" + body_ +
         "<p id=\"image-check\">images not checked (no script)</p>\n"
         "<script>window.addEventListener('load',function(){var im=document.querySelectorAll("
         "'img.report-image'),ok=0;for(var i=0;i<im.length;i++){if(im[i].complete&&"
         "im[i].naturalWidth>0)ok++;}document.getElementById('image-check').textContent="
         "'images loaded '+ok+' of '+im.length;});</script>\n</body></html>\n";
}

void HtmlReport::Write(const std::string& path) const { WriteFileAtomic(path, Html()); }

}  // namespace fringe
