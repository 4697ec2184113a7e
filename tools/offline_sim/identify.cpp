#include "offline_sim/identify.hpp"

#include <algorithm>
#include <cmath>
#include <cstdint>
#include <cstdlib>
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

const char* const kIdentifyUsage =
    "usage: pdr-identify RECORD.csv [--time COL] [--input COL] [--output COL] [--from S] [--to S]\n"
    "                    [--structure fopdt|ipdt] [--max-dead-time S] [--lines auto|none|F1,F2,...]\n"
    "                    [--warmup S] [--u0 U] [--relay U0,D_HIGH,D_LOW,HYSTERESIS,Y_REF] [--plot FILE.png] [--yaml FILE]\n"
    "                    [--tune PDRD.yaml [--margin M] [--set KEY=VALUE]... [--tuning TAU,SIGMA,A,B]]\n"
    "  RECORD.csv     a CSV with a header: pdrd --trace, pdrctl record, or any (t_s, u, y by default)\n"
    "  --time/--input/--output  the columns of t (s), the command u and the measured y\n"
    "  --from/--to    the stretch of the record to use (s); its fitted part (after --warmup) must start at rest\n"
    "  --structure    fopdt (default) or ipdt (an integrating axis)\n"
    "  --lines        periodic disturbance lines fitted with the model: auto (default: found in the residual\n"
    "                 of a first fit), none, or their frequencies in Hz (refined by the fit; more are found)\n"
    "  --warmup       the first S s of the record drive the model but are not fitted (pdrd's records begin\n"
    "                 with the loop's own cycles before the experiment)\n"
    "  --u0           the command of the operating point (default: u at the end of the warm-up)\n"
    "  --relay        the record is a relay experiment with these settings: its limit-cycle relations\n"
    "                 start the fit and are its cross-check\n"
    "  --plot         a PNG of y, the fitted response and u (needs gnuplot-nox)\n"
    "  --yaml         write the model: block to FILE\n"
    "  --tune         the controller of PDRD.yaml with the identified model: the smallest λ whose loop stays\n"
    "                 stable over the model's ±3σ uncertainty with the margin M (default 1.5); --set overrides\n"
    "                 a key of PDRD.yaml as pdrd's own --set does; --tuning the controller's τ, σ and Q\n"
    "                 (the running ones pdrd printed)\n";


IdentifyCommand parse_identify_command(const std::vector<std::string>& args) {
  IdentifyCommand c;
  c.options.fit.find_lines = true;  // --lines auto, as pdrd's own fit
  const auto usage = [](const std::string& what) { throw UsageError(what); };
  const auto number = [&](const std::string& option, const std::string& v) {
    char* end = nullptr;
    const double x = std::strtod(v.c_str(), &end);
    if (end == v.c_str() || *end != '\0' || !std::isfinite(x)) usage(option + " " + v + ": not a finite number");
    return x;
  };
  for (std::size_t i = 0; i < args.size(); ++i) {
    const std::string& a = args[i];
    const auto value = [&]() -> std::string {
      if (i + 1 >= args.size()) usage(a + " needs a value");
      return args[++i];
    };
    if (a == "--help" || a == "-h") {
      c.help = true;
      return c;
    }
    if (a == "--time") c.columns.time = value();
    else if (a == "--input") c.columns.input = value();
    else if (a == "--output") c.columns.output = value();
    else if (a == "--from") c.columns.from_s = number(a, value());
    else if (a == "--to") c.columns.to_s = number(a, value());
    else if (a == "--max-dead-time") {
      c.options.fit.max_dead_time_s = number(a, value());
      if (!(c.options.fit.max_dead_time_s > 0.0)) usage("--max-dead-time must be > 0");
    } else if (a == "--structure") {
      const std::string s = value();
      if (s == "fopdt") c.options.fit.structure = analysis::ModelStructure::Fopdt;
      else if (s == "ipdt") c.options.fit.structure = analysis::ModelStructure::Ipdt;
      else usage("--structure " + s + ": fopdt or ipdt");
    } else if (a == "--relay") {
      std::stringstream ss(value());
      std::string cell;
      std::vector<double> v;
      while (std::getline(ss, cell, ',')) v.push_back(number("--relay", cell));
      if (v.size() != 5) usage("--relay needs U0,D_HIGH,D_LOW,HYSTERESIS,Y_REF (5 numbers)");
      if (!(v[1] > 0.0) || !(v[2] > 0.0) || !(v[3] >= 0.0)) usage("--relay: D_HIGH, D_LOW > 0 and HYSTERESIS >= 0");
      c.options.relay = analysis::RelaySettings{.u0 = v[0], .d_high = v[1], .d_low = v[2], .hysteresis = v[3], .y_ref = v[4]};
    } else if (a == "--lines") {
      const std::string v = value();
      c.options.fit.lines_hz.clear();
      c.options.fit.find_lines = v == "auto";
      if (v != "auto" && v != "none") {
        std::stringstream ss(v);
        std::string cell;
        while (std::getline(ss, cell, ',')) {
          const double f = number("--lines", cell);
          if (!(f > 0.0)) usage("--lines " + cell + ": a frequency must be > 0 Hz");
          c.options.fit.lines_hz.push_back(f);
        }
        if (c.options.fit.lines_hz.empty()) usage("--lines: auto, none or frequencies in Hz");
        c.options.fit.find_lines = true;
      }
    } else if (a == "--warmup") {
      c.options.fit.fit_from_s = number(a, value());
      if (!(c.options.fit.fit_from_s >= 0.0)) usage("--warmup must be >= 0");
    } else if (a == "--u0") c.options.fit.operating_u = number(a, value());
    else if (a == "--tune") c.tune = value();
    else if (a == "--set") c.tune_overrides.push_back(value());
    else if (a == "--tuning") {
      std::stringstream ss(value());
      std::string cell;
      std::vector<double> v;
      while (std::getline(ss, cell, ',')) v.push_back(number("--tuning", cell));
      if (v.size() != 4) usage("--tuning needs TAU,SIGMA,A,B (4 numbers)");
      if (!(v[0] > 0.0) || !(v[1] > 0.0) || !(v[2] >= 0.0) || !(v[3] >= 0.0))
        usage("--tuning: TAU, SIGMA > 0 and A, B >= 0");
      c.tuning = std::array<double, 4>{v[0], v[1], v[2], v[3]};
    }
    else if (a == "--margin") {
      c.lambda.margin = number(a, value());
      if (!(c.lambda.margin >= 1.0)) usage("--margin must be >= 1");
    } else if (a == "--plot") c.plot = value();
    else if (a == "--yaml") c.yaml = value();
    else if (!a.empty() && a[0] == '-') usage("unknown option " + a);
    else if (c.record_path.empty()) c.record_path = a;
    else usage("one record only (" + a + ")");
  }
  if (c.record_path.empty()) usage("no record given");
  if ((!c.tune_overrides.empty() || c.tuning) && c.tune.empty())
    usage("--set and --tuning apply to --tune's PDRD.yaml: give --tune");
  if (c.options.relay && c.options.fit.operating_u) usage("--u0 and --relay: the relay's U0 is the operating point");
  if (c.options.relay && c.options.fit.structure != analysis::ModelStructure::Fopdt)
    usage("--relay identifies a FOPDT (--structure fopdt)");
  return c;
}

}  // namespace pdr::sim
