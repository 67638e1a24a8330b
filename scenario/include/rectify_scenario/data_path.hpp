// Where the programs find their data files (the robot URDF, the scenario
// files, the plot scripts) from a relative name such as
// "scenarios/paper.toml", so that the same binary works from its build tree
// and from any installed prefix (docs/reference.md, "Data files").
//
// A relative path resolves to the first of:
//   1. $RECTIFY_DATA_DIR/<path>, if that environment variable is set (not empty);
//   2. <directory of the running executable>/../share/rectify/<path>, if that
//      file exists (an installed program: <prefix>/bin/x finds <prefix>/share/rectify);
//   3. <source tree>/<path> (RECTIFY_SOURCE_DIR, compiled in), if that file
//      exists (a program run from its build tree);
//   4. <path> as given, relative to the working directory.
// An empty or absolute path is returned as given.
#pragma once

#include <optional>
#include <string>

namespace rectify {

// The directories data_path() tries, in its order.
struct DataRoots {
  std::optional<std::string> data_dir;  // $RECTIFY_DATA_DIR; taken whether or not the file is there
  std::string install_dir;              // <exe dir>/../share/rectify ("": unknown); taken if the file exists
  std::string source_dir;               // the source tree ("": none); taken if the file exists
};

// The roots of this process: the environment, /proc/self/exe, RECTIFY_SOURCE_DIR.
DataRoots data_roots();
// `path` resolved against `roots` (the rules above).
std::string data_path(const std::string& path, const DataRoots& roots);
// `path` resolved against data_roots().
std::string data_path(const std::string& path);
// The running executable, from /proc/self/exe ("" if it cannot be read).
std::string executable_path();

}  // namespace rectify
