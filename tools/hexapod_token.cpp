// hexapod-token: login tokens for hexapodd (docs/security.md).
//
//   hexapod-token add --file /etc/hexapodd/tokens --name alice --role operator
//   hexapod-token list --file /etc/hexapodd/tokens
//   hexapod-token remove --file /etc/hexapodd/tokens --name alice
//
// `add` prints the new token once; the file keeps only its SHA-256. The file is
// created readable by its owner only (hexapodd refuses any other mode). hexapodd
// reads it when it starts and again on SIGHUP (systemctl reload hexapodd).
#include <fcntl.h>
#include <sys/stat.h>
#include <unistd.h>

#include <CLI/CLI.hpp>
#include <cerrno>
#include <cstdio>
#include <cstring>
#include <fmt/format.h>
#include <fstream>
#include <sstream>
#include <string>
#include <vector>

#include "hexapod/server/access.hpp"

namespace {

using hexapod::server::AccessOptions;
using hexapod::server::AccessPolicy;

int fail(const std::string& message) {
  std::fprintf(stderr, "hexapod-token: %s\n", message.c_str());
  return 1;
}

std::vector<std::string> read_lines(const std::string& file) {
  std::vector<std::string> lines;
  std::ifstream in(file);
  for (std::string line; std::getline(in, line);) lines.push_back(line);
  return lines;
}

std::string first_word(const std::string& line) {
  std::istringstream words(line);
  std::string word;
  words >> word;
  return word;
}

bool write_all(int fd, const std::string& text) {
  std::size_t done = 0;
  while (done < text.size()) {
    const ssize_t n = ::write(fd, text.data() + done, text.size() - done);
    if (n <= 0) return false;
    done += static_cast<std::size_t>(n);
  }
  return ::fsync(fd) == 0;
}

// The whole file replaced at once: written beside it (mode 0600), then renamed over it.
std::string replace_file(const std::string& file, const std::vector<std::string>& lines) {
  const std::string temporary = file + ".new";
  const int fd = ::open(temporary.c_str(), O_WRONLY | O_CREAT | O_TRUNC, 0600);
  if (fd < 0) return fmt::format("cannot write {}: {}", temporary, std::strerror(errno));
  std::string text;
  for (const auto& line : lines) text += line + "\n";
  const bool written = write_all(fd, text);
  ::close(fd);
  if (!written || ::rename(temporary.c_str(), file.c_str()) != 0) {
    ::unlink(temporary.c_str());
    return fmt::format("cannot replace {}: {}", file, std::strerror(errno));
  }
  return {};
}

// The file as hexapodd would read it: its mode, owner and every line checked.
std::string check_file(const std::string& file) {
  AccessOptions options;
  options.tokens_file = file;
  auto policy = AccessPolicy::load(options);
  return policy ? std::string() : policy.error().desc;
}

}  // namespace

int main(int argc, char** argv) {
  CLI::App app{"hexapod-token: login tokens for hexapodd (the file keeps SHA-256 hashes only)"};
  app.require_subcommand(1);
  std::string file, name, role = "operator";

  auto* add = app.add_subcommand("add", "make a token for NAME with ROLE; prints it once");
  add->add_option("--file", file, "tokens file (created with mode 0600)")->required();
  add->add_option("--name", name, "who the token is for (one word)")->required();
  add->add_option("--role", role, "observer or operator")->capture_default_str()->check(CLI::IsMember({"observer", "operator"}));
  auto* list = app.add_subcommand("list", "the names and roles in the file");
  list->add_option("--file", file, "tokens file")->required();
  auto* remove = app.add_subcommand("remove", "remove NAME's token");
  remove->add_option("--file", file, "tokens file")->required();
  remove->add_option("--name", name, "whose token")->required();
  CLI11_PARSE(app, argc, argv);

  const bool exists = ::access(file.c_str(), F_OK) == 0;
  if (exists) {
    if (auto problem = check_file(file); !problem.empty()) return fail(problem);
  }
  std::vector<std::string> lines = exists ? read_lines(file) : std::vector<std::string>{};

  if (list->parsed()) {
    if (!exists) return fail(file + " does not exist");
    for (const auto& line : lines) {
      std::istringstream words(line);
      std::string who, what;
      if ((words >> who >> what) && who[0] != '#') std::printf("%s %s\n", who.c_str(), what.c_str());
    }
    return 0;
  }

  if (name.empty() || name.find_first_of(" \t#") != std::string::npos || name[0] == '#')
    return fail("--name must be one word without '#', got '" + name + "'");
  std::vector<std::string> kept;
  bool found = false;
  for (const auto& line : lines) {
    const bool same = first_word(line) == name;
    found = found || same;
    if (!same) kept.push_back(line);
  }

  if (remove->parsed()) {
    if (!found) return fail(fmt::format("{} has no token in {}", name, file));
    if (auto error = replace_file(file, kept); !error.empty()) return fail(error);
    std::printf("removed %s's token from %s; reload hexapodd (SIGHUP) for it to take effect\n", name.c_str(), file.c_str());
    return 0;
  }

  if (found) return fail(fmt::format("{} already has a token in {}: remove it first", name, file));
  auto token = hexapod::server::new_token();
  if (!token) return fail(token.error().desc);
  const auto parsed_role = hexapod::server::role_from_string(role);
  kept.push_back(hexapod::server::token_line({name, *parsed_role}, token.value()));
  if (auto error = replace_file(file, kept); !error.empty()) return fail(error);
  if (auto problem = check_file(file); !problem.empty()) return fail(problem);
  std::printf("%s\n", token.value().c_str());
  std::fprintf(stderr, "token for %s (%s) stored as its SHA-256 in %s; it is shown only now. Reload hexapodd (SIGHUP) to use it.\n",
               name.c_str(), role.c_str(), file.c_str());
  return 0;
}
