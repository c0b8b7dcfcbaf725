#pragma once
// Shared by the CLI commands: output folders, result files, the terminal progress line.
#include <string>

#include "engine/experiments/experiment.hpp"

namespace regocal {

// Creates the folder (and parents); throws std::runtime_error naming it when that fails.
void ensure_directory(const std::string& dir);
// Writes pretty JSON to a file.
void write_json_file(const std::string& path, const json& value);
// A progress callback printing one line per report to stderr; on a terminal it rewrites the line.
std::function<void(const Progress&)> terminal_progress();

}  // namespace regocal
