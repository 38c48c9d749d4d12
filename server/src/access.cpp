#include "hexapod/server/access.hpp"

#include <openssl/crypto.h>
#include <openssl/evp.h>
#include <openssl/rand.h>
#include <sys/stat.h>
#include <unistd.h>

#include <array>
#include <charconv>
#include <fmt/format.h>
#include <fstream>
#include <sstream>

namespace hexapod::server {

namespace asio = boost::asio;
namespace reason = dev::reason;
using protocol::Op;
using protocol::Request;

namespace {

// Every address in its v6 form, so that one comparison serves both families.
asio::ip::address_v6 as_v6(const asio::ip::address& address) {
  return address.is_v4() ? asio::ip::make_address_v6(asio::ip::v4_mapped, address.to_v4()) : address.to_v6();
}

bool in_network(const asio::ip::address_v6& address, const asio::ip::address_v6& base, int prefix) {
  const auto a = address.to_bytes();
  const auto b = base.to_bytes();
  for (int bit = 0; bit < prefix; bit += 8) {
    const int bits = std::min(8, prefix - bit);
    const auto mask = static_cast<unsigned char>(0xFF << (8 - bits));
    const auto i = static_cast<std::size_t>(bit / 8);
    if ((a[i] & mask) != (b[i] & mask)) return false;
  }
  return true;
}

bool is_loopback_address(const asio::ip::address& address) {
  if (address.is_loopback()) return true;
  return address.is_v6() && address.to_v6().is_v4_mapped() &&
         asio::ip::make_address_v4(asio::ip::v4_mapped, address.to_v6()).is_loopback();
}

// "10.2.0.0/16" into a v6 base and prefix; the error names what is wrong.
std::optional<std::string> parse_network(const std::string& text, asio::ip::address_v6& base, int& prefix) {
  const auto slash = text.find('/');
  const std::string host = text.substr(0, slash);
  boost::system::error_code ec;
  const auto address = asio::ip::make_address(host, ec);
  if (ec) return fmt::format("'{}' is not an IPv4 or IPv6 address", host);
  const int full = address.is_v4() ? 32 : 128;
  int bits = full;
  if (slash != std::string::npos) {
    const std::string length = text.substr(slash + 1);
    const auto [end, error] = std::from_chars(length.data(), length.data() + length.size(), bits);
    if (error != std::errc{} || end != length.data() + length.size() || bits < 0 || bits > full)
      return fmt::format("prefix length '{}' must be a number from 0 to {}", length, full);
  }
  base = as_v6(address);
  prefix = address.is_v4() ? bits + 96 : bits;
  return std::nullopt;
}

bool same_hash(const std::string& a, const std::string& b) {
  return a.size() == b.size() && CRYPTO_memcmp(a.data(), b.data(), a.size()) == 0;
}

bool is_lower_hex(std::string_view text) {
  for (char c : text)
    if (!((c >= '0' && c <= '9') || (c >= 'a' && c <= 'f'))) return false;
  return true;
}

}  // namespace

const char* to_string(Role role) {
  switch (role) {
    case Role::None: return "none";
    case Role::Observer: return "observer";
    case Role::Operator: return "operator";
  }
  return "none";
}

std::optional<Role> role_from_string(std::string_view name) {
  if (name == "none") return Role::None;
  if (name == "observer") return Role::Observer;
  if (name == "operator") return Role::Operator;
  return std::nullopt;
}

AccessPolicy::AccessPolicy() = default;

dev::Result<AccessPolicy> AccessPolicy::load(const AccessOptions& options) {
  AccessPolicy policy;
  for (std::size_t i = 0; i < options.rules.size(); ++i) {
    Network n;
    asio::ip::address_v6 base;
    if (auto error = parse_network(options.rules[i].network, base, n.prefix))
      return dev::Error{reason::kInvalidValue, fmt::format("access rule {} (\"{}\"): {}", i + 1, options.rules[i].network, *error)};
    n.base = base;
    n.role = options.rules[i].role;
    policy.rules_.push_back(n);
  }
  if (options.tokens_file.empty()) return policy;

  const std::string& file = options.tokens_file;
  struct stat info {};
  if (::stat(file.c_str(), &info) != 0)
    return dev::Error{reason::kInvalidValue, fmt::format("tokens file {}: cannot be read (does it exist?)", file)};
  if ((info.st_mode & 077) != 0)
    return dev::Error{reason::kPermissionDenied,
                      fmt::format("tokens file {} may be read by its group or others (mode {:04o}): run chmod 600 {}", file,
                                  info.st_mode & 07777, file)};
  if (info.st_uid != ::geteuid())
    return dev::Error{reason::kPermissionDenied, fmt::format("tokens file {} belongs to uid {}, not to the daemon's user "
                                                             "(uid {}): chown it to the user hexapodd runs as",
                                                             file, info.st_uid, ::geteuid())};
  std::ifstream in(file);
  if (!in) return dev::Error{reason::kInvalidValue, fmt::format("tokens file {}: cannot be opened", file)};
  std::string line;
  for (int number = 1; std::getline(in, line); ++number) {
    std::istringstream words(line);
    std::string name, role, hash, extra;
    if (!(words >> name) || name[0] == '#') continue;
    const auto parsed_role = words >> role ? role_from_string(role) : std::nullopt;
    if (!parsed_role)
      return dev::Error{reason::kInvalidValue, fmt::format("tokens file {} line {}: role '{}' must be observer or operator "
                                                           "(lines are: NAME ROLE SHA256-HEX)",
                                                           file, number, role)};
    if (!(words >> hash) || hash.size() != 64 || !is_lower_hex(hash) || (words >> extra))
      return dev::Error{reason::kInvalidValue, fmt::format("tokens file {} line {}: expected NAME ROLE SHA256-HEX (64 "
                                                           "lowercase hex digits); hexapod-token writes such lines",
                                                           file, number)};
    policy.tokens_.push_back(Token{TokenUser{name, *parsed_role}, hash});
  }
  return policy;
}

std::vector<std::pair<TokenUser, std::string>> AccessPolicy::users() const {
  std::vector<std::pair<TokenUser, std::string>> out;
  for (const auto& t : tokens_) out.emplace_back(t.user, t.sha256_hex);
  return out;
}

std::optional<Role> AccessPolicy::role_of(const asio::ip::address& address) const {
  if (rules_.empty()) return is_loopback_address(address) ? std::optional<Role>(Role::Operator) : std::nullopt;
  const auto v6 = as_v6(address);
  const Network* best = nullptr;
  for (const Network& n : rules_)
    if (in_network(v6, n.base, n.prefix) && (!best || n.prefix > best->prefix)) best = &n;
  return best ? std::optional<Role>(best->role) : std::nullopt;
}

std::optional<TokenUser> AccessPolicy::login(std::string_view token) const {
  const std::string hash = sha256_hex(token);
  std::optional<TokenUser> found;
  // Every entry is compared, in constant time: no timing tells how close a guess was.
  for (const Token& t : tokens_)
    if (same_hash(hash, t.sha256_hex) && !found) found = t.user;
  return found;
}

std::string bind_host(const std::string& bind_address) {
  if (bind_address.empty() || bind_address == "*") return "0.0.0.0";
  if (bind_address == "localhost") return "127.0.0.1";
  return bind_address;
}

dev::Status check_bind(const std::string& bind_address, const AccessOptions& options) {
  boost::system::error_code ec;
  const auto address = asio::ip::make_address(bind_host(bind_address), ec);
  if (ec) return dev::Error{reason::kInvalidValue, fmt::format("bad bind address '{}': {}", bind_address, ec.message())};
  if (is_loopback_address(address) || !options.rules.empty()) return dev::ok_status();
  return dev::Error{reason::kPermissionDenied,
                    fmt::format("listening on {} (not loopback) needs an access list: add \"access\": {{\"rules\": "
                                "[{{\"network\": \"10.0.0.0/24\", \"role\": \"operator\"}}, ...]}} to the \"server\" "
                                "section of the configuration (docs/security.md), or listen on 127.0.0.1",
                                bind_address)};
}

RequestNeeds needs_of(const Request& request, const dev::Registry& registry) {
  return needs_of(request, request.device, registry);
}

RequestNeeds needs_of(const Request& request, const std::string& device_name, const dev::Registry& registry) {
  RequestNeeds needs;
  needs.role = protocol::op_info(request.op).role;
  // Only a write and a command reach into a device: what a lock reserves, and what the
  // command's CommandInfo asks for beyond its op's row.
  if (request.op != Op::Write && request.op != Op::Command) return needs;
  needs.lock = request.op == Op::Write;
  auto device = registry.find(device_name);
  if (!device) return needs;  // the dispatcher names what is unknown
  needs.device = device.value()->name();
  if (request.op != Op::Command) return needs;
  for (const auto& info : device.value()->command_infos()) {
    if (info.name != request.name) continue;
    // An unknown command needs no more than observer: the dispatcher names it.
    if (info.moves || info.stops) needs.role = Role::Operator;
    needs.lock = info.moves;
    needs.stops = info.stops;
  }
  return needs;
}

Role required_role(const Request& request, const dev::Registry& registry) { return needs_of(request, registry).role; }
bool stops_motion(const Request& request, const dev::Registry& registry) { return needs_of(request, registry).stops; }
bool needs_lock(const Request& request, const dev::Registry& registry) { return needs_of(request, registry).lock; }

std::string sha256_hex(std::string_view text) {
  std::array<unsigned char, EVP_MAX_MD_SIZE> digest{};
  unsigned int size = 0;
  if (EVP_Digest(text.data(), text.size(), digest.data(), &size, EVP_sha256(), nullptr) != 1) return {};
  std::string hex;
  for (unsigned int i = 0; i < size; ++i) hex += fmt::format("{:02x}", digest[i]);
  return hex;
}

dev::Result<std::string> new_token() {
  std::array<unsigned char, 32> bytes{};
  if (RAND_bytes(bytes.data(), static_cast<int>(bytes.size())) != 1)
    return dev::Error{reason::kInternal, "the system's random generator failed: no token made"};
  std::string hex;
  for (unsigned char b : bytes) hex += fmt::format("{:02x}", b);
  return hex;
}

std::string token_line(const TokenUser& user, std::string_view token) {
  return fmt::format("{} {} {}", user.name, to_string(user.role), sha256_hex(token));
}

}  // namespace hexapod::server
