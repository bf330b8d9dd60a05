#pragma once
// Running a program as a user would, for the tests of the `dvs` command: a shell command line run
// in a folder, its exit status and what it wrote to stdout and stderr; and a file's bytes.
#include <cstdlib>
#include <fstream>
#include <sstream>
#include <string>

#include <sys/wait.h>

namespace dvs::test {

/// The whole content of a file ("" when it cannot be read).
inline std::string slurp(const std::string& path) {
  std::ifstream in(path, std::ios::binary);
  std::stringstream s;
  s << in.rdbuf();
  return s.str();
}

struct ProgramResult {
  int status = -1;  ///< exit status (-1: killed by a signal)
  std::string out, err;
};

/// Runs `command` through the shell in `folder`, stdout and stderr captured in files there.
inline ProgramResult run_in_folder(const std::string& folder, const std::string& command) {
  const std::string cmd = "cd '" + folder + "' && " + command + " > cli.out 2> cli.err";
  const int raw = std::system(cmd.c_str());
  ProgramResult r;
  r.status = WIFEXITED(raw) ? WEXITSTATUS(raw) : -1;
  r.out = slurp(folder + "/cli.out");
  r.err = slurp(folder + "/cli.err");
  return r;
}

}  // namespace dvs::test
