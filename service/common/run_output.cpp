#include "service/common/run_output.hpp"

#include <filesystem>
#include <iostream>
#include <unistd.h>

#include "engine/io/svg_plot.hpp"

namespace regocal {

void ensure_directory(const std::string& dir) {
  std::error_code ec;
  std::filesystem::create_directories(dir, ec);
  if (ec || !std::filesystem::is_directory(dir)) throw std::runtime_error("cannot create output folder '" + dir + "'");
}

void write_json_file(const std::string& path, const json& value) { write_text_file(path, value.dump(2) + "\n"); }

std::function<void(const Progress&)> terminal_progress() {
  const bool tty = isatty(STDERR_FILENO) != 0;
  return [tty](const Progress& p) {
    int pct = static_cast<int>(100.0 * p.fraction + 0.5);
    if (tty)
      std::cerr << "\r\033[K[" << pct << "%] " << p.message << std::flush;
    else
      std::cerr << "[" << pct << "%] " << p.message << "\n";
  };
}

}  // namespace regocal
