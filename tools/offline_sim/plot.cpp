#include "offline_sim/plot.hpp"

#include <sys/stat.h>
#include <sys/wait.h>
#include <unistd.h>

#include <charconv>
#include <cstdio>
#include <cstdlib>
#include <string_view>

#include "common/shell_word.hpp"

namespace pdr::sim {

namespace {

const char* color_of(control::ControllerKind k) {
  switch (k) {
    case control::ControllerKind::Pi: return "#7f7f7f";
    case control::ControllerKind::Smith: return "#ff7f0e";
    case control::ControllerKind::Astrom: return "#1f77b4";
    case control::ControllerKind::Proposed: return "#d62728";
    case control::ControllerKind::ProposedLag: return "#2ca02c";
  }
  return "#000000";
}

// proposed-lag is dashed: where it coincides with proposed, both stay visible.
const char* dash_of(control::ControllerKind k) {
  return k == control::ControllerKind::ProposedLag ? " dashtype 2" : "";
}

// Removes the temporary data file however write_plot() leaves.
struct TempFile {
  std::string path;
  ~TempFile() {
    if (!path.empty()) ::unlink(path.c_str());
  }
};

}  // namespace

std::string gp_quote(std::string_view s) {
  std::string out = "'";
  for (const char c : s) out += c == '\'' ? std::string("''") : std::string(1, c);
  return out + "'";
}

void append_number(std::string& out, double v) {
  char buf[32];
  const auto res = std::to_chars(buf, buf + sizeof buf, v, std::chars_format::general, 8);
  out.append(buf, res.ptr);
}

std::string find_gnuplot() {
  const char* env = std::getenv("PATH");
  const std::string_view path = env ? env : "/usr/local/bin:/usr/bin:/bin";
  std::size_t start = 0;
  while (start <= path.size()) {
    const std::size_t colon = path.find(':', start);
    const std::string_view dir = path.substr(start, colon == std::string_view::npos ? std::string_view::npos : colon - start);
    const std::string candidate = (dir.empty() ? std::string(".") : std::string(dir)) + "/gnuplot";
    struct stat st {};
    if (::stat(candidate.c_str(), &st) == 0 && S_ISREG(st.st_mode) && ::access(candidate.c_str(), X_OK) == 0)
      return candidate;
    if (colon == std::string_view::npos) break;
    start = colon + 1;
  }
  return "";
}

void require_gnuplot() {
  if (find_gnuplot().empty())
    throw PlotError("--plot needs gnuplot, which is not on PATH: install the Debian package gnuplot-nox "
                    "(apt-get install gnuplot-nox, or tools/install-deps.sh)");
}

void write_plot(const std::string& png_path, const config::Scenario& sc, const std::vector<RunResult>& runs) {
  require_gnuplot();

  std::vector<const RunResult*> shown;
  for (const RunResult& r : runs)
    if (!r.refused && r.trace && r.trace->size() > 0) shown.push_back(&r);
  if (shown.empty()) throw PlotError("--plot: no controller run to plot");

  // Data: one block per run (gnuplot `index i`), columns t r y u, subsampled to kMaxPlotPoints.
  std::string text;
  for (const RunResult* r : shown) {
    const Trace& t = *r->trace;
    const std::size_t stride = (t.size() + kMaxPlotPoints - 1) / kMaxPlotPoints;
    text += "# " + r->controller + "\n";
    for (std::size_t i = 0; i < t.size(); i += stride) {
      append_number(text, t.t_s[i]);
      text += ' ';
      append_number(text, t.r[i]);
      text += ' ';
      append_number(text, t.y[i]);
      text += ' ';
      append_number(text, t.u[i]);
      text += '\n';
    }
    text += "\n\n";
  }

  std::string title = sc.name;
  if (!sc.description.empty()) title += ": " + sc.description;
  std::string script;
  script += "set multiplot layout 2,1 title " + gp_quote(title) + "\n";
  const std::string file = kPlotData;
  script += "set ylabel 'r, y'\nunset xlabel\n";
  script += "plot " + file + " index 0 using 1:2 with lines dashtype 2 lc rgb '#000000' lw 1.5 title 'r'";
  for (std::size_t i = 0; i < shown.size(); ++i)
    script += ", " + file + " index " + std::to_string(i) + " using 1:3 with lines lw 1.2" + dash_of(shown[i]->kind) +
              " lc rgb '" + color_of(shown[i]->kind) + "' title " + gp_quote("y " + shown[i]->controller);
  script += "\nset ylabel 'u'\nset xlabel 't (s)'\nplot ";
  for (std::size_t i = 0; i < shown.size(); ++i)
    script += (i ? ", " : "") + file + " index " + std::to_string(i) + " using 1:4 with lines lw 1.0" +
              dash_of(shown[i]->kind) + " lc rgb '" + color_of(shown[i]->kind) + "' title " +
              gp_quote("u " + shown[i]->controller);
  script += "\nunset multiplot\n";
  run_gnuplot(png_path, script, text);
}

void run_gnuplot(const std::string& png_path, const std::string& body, const std::string& data_text) {
  const std::string gnuplot = find_gnuplot();
  if (gnuplot.empty()) require_gnuplot();
  TempFile data;
  {
    char name[] = "/tmp/pdr-plot-XXXXXX";
    const int fd = ::mkstemp(name);
    if (fd < 0) throw PlotError("--plot: cannot create a temporary data file in /tmp");
    data.path = name;
    std::size_t written = 0;
    while (written < data_text.size()) {
      const ssize_t n = ::write(fd, data_text.data() + written, data_text.size() - written);
      if (n <= 0) {
        ::close(fd);
        throw PlotError("--plot: cannot write the temporary data file " + data.path);
      }
      written += static_cast<std::size_t>(n);
    }
    ::close(fd);
  }
  std::string script;
  script += "if (strstrt(GPVAL_TERMINALS, 'pngcairo') > 0) {\n"
            "  set terminal pngcairo size 1400,900 noenhanced font 'Sans,11' linewidth 1\n"
            "} else {\n"
            "  set terminal png size 1400,900 noenhanced\n"
            "}\n";
  script += "set output " + gp_quote(png_path) + "\n";
  script += "set datafile commentschars '#'\n"
            "set grid lc rgb '#dddddd'\n"
            "set key outside right top vertical box\n"
            "set lmargin 10\n";
  // The body names its data kPlotData: here it becomes the temporary file.
  const std::string file = gp_quote(data.path);
  const std::string_view mark = kPlotData;
  for (std::size_t at = 0; at < body.size();) {
    const std::size_t next = body.find(mark, at);
    if (next == std::string::npos) {
      script.append(body, at, std::string::npos);
      break;
    }
    script.append(body, at, next - at);
    script += file;
    at = next + mark.size();
  }
  script += "\nset output\n";
  FILE* pipe = ::popen(shell_word(gnuplot).c_str(), "w");
  if (!pipe) throw PlotError("--plot: cannot start " + gnuplot);
  const bool sent = std::fwrite(script.data(), 1, script.size(), pipe) == script.size();
  const int status = ::pclose(pipe);
  if (!sent || status == -1 || !WIFEXITED(status) || WEXITSTATUS(status) != 0)
    throw PlotError("--plot: gnuplot failed writing " + png_path + " (exit status " +
                    std::to_string(WIFEXITED(status) ? WEXITSTATUS(status) : -1) + ")");
  struct stat st {};
  if (::stat(png_path.c_str(), &st) != 0 || st.st_size == 0)
    throw PlotError("--plot: gnuplot wrote no image to " + png_path);
}

}  // namespace pdr::sim
