#include "offline_sim/identify.hpp"

#include <algorithm>
#include <cmath>
#include <cstdint>
#include <fstream>
#include <sstream>

#include "common/format.hpp"
#include "offline_sim/plot.hpp"

namespace pdr::sim {

namespace {


std::vector<std::string> split(const std::string& line) {
  std::vector<std::string> out;
  std::stringstream ss(line);
  std::string cell;
  while (std::getline(ss, cell, ',')) out.push_back(cell);
  if (!line.empty() && line.back() == ',') out.emplace_back();
  return out;
}

}  // namespace

IoRecord read_record(const std::string& path, const RecordColumns& cols) {
  std::ifstream in(path);
  if (!in) throw RecordError(path + ": cannot open the record");
  std::string line;
  if (!std::getline(in, line)) throw RecordError(path + ": empty record");
  if (!line.empty() && line.back() == '\r') line.pop_back();
  const std::vector<std::string> header = split(line);
  const auto column = [&](const std::string& name, const char* option) -> std::size_t {
    for (std::size_t i = 0; i < header.size(); ++i)
      if (header[i] == name) return i;
    std::string names;
    for (const std::string& h : header) names += (names.empty() ? "" : ", ") + h;
    throw RecordError(path + ":1: no column '" + name + "' (" + option + "; the header has " + names + ")");
  };
  const std::size_t ct = column(cols.time, "--time"), cu = column(cols.input, "--input"),
                    cy = column(cols.output, "--output");
  std::vector<double> t, u, y;
  std::size_t lineno = 1;
  while (std::getline(in, line)) {
    ++lineno;
    if (!line.empty() && line.back() == '\r') line.pop_back();
    if (line.empty()) continue;
    const std::vector<std::string> cells = split(line);
    if (cells.size() != header.size())
      throw RecordError(path + ":" + std::to_string(lineno) + ": " + std::to_string(cells.size()) +
                        " cells, the header has " + std::to_string(header.size()));
    const auto num = [&](std::size_t c) {
      char* end = nullptr;
      const double v = std::strtod(cells[c].c_str(), &end);
      if (end == cells[c].c_str() || *end != '\0' || !std::isfinite(v))
        throw RecordError(path + ":" + std::to_string(lineno) + ": " + header[c] + " = '" + cells[c] +
                          "' is not a finite number");
      return v;
    };
    const double tv = num(ct);
    if (!t.empty() && !(tv > t.back()))
      throw RecordError(path + ":" + std::to_string(lineno) + ": " + cols.time + " does not increase");
    if (tv < cols.from_s || tv > cols.to_s) continue;
    t.push_back(tv);
    u.push_back(num(cu));
    y.push_back(num(cy));
  }
  try {
    return analysis::on_grid(t, u, y, cols.time);
  } catch (const std::invalid_argument& e) {
    throw RecordError(path + ": " + e.what());
  }
}

void write_identification_plot(const std::string& png, const std::string& title, const IoRecord& rec,
                               const Identification& id) {
  std::string text;
  const std::size_t stride = (rec.t.size() + kMaxPlotPoints - 1) / kMaxPlotPoints;
  for (std::size_t i = 0; i < rec.t.size(); i += stride) {
    append_number(text, rec.t[i]);
    text += ' ';
    append_number(text, rec.y[i]);
    text += ' ';
    append_number(text, i < id.fit.y_fit.size() ? id.fit.y_fit[i] : rec.y[i]);
    text += ' ';
    append_number(text, rec.u[i]);
    text += '\n';
  }
  const auto q = [](const std::string& s) { return gp_quote(s); };
  const std::string model = id.fit.model().to_string() + ", fit " + format_number(id.fit.nrmse_percent) + " %";
  std::string body = "set multiplot layout 2,1 title " + q(title + ": " + model) + "\n";
  body += std::string("set ylabel 'y'\nunset xlabel\nplot ") + kPlotData +
          " using 1:2 with lines lw 1.0 lc rgb '#1f77b4' title 'measured y', " + kPlotData +
          " using 1:3 with lines lw 1.6 lc rgb '#d62728' title 'fitted model'\n";
  body += std::string("set ylabel 'u'\nset xlabel 't (s)'\nplot ") + kPlotData +
          " using 1:4 with lines lw 1.0 lc rgb '#000000' title 'u'\nunset multiplot\n";
  run_gnuplot(png, body, text);
}

}  // namespace pdr::sim
