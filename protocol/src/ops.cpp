#include "hexapod/protocol/ops.hpp"

#include <fmt/format.h>

namespace hexapod::protocol {

const char* to_string(Op op) {
  // A Request built in process may carry any value of the enum's type.
  return static_cast<std::size_t>(op) < kOps.size() ? op_info(op).name : "unknown";
}

std::optional<Op> op_from_string(std::string_view name) {
  for (const auto& row : kOps)
    if (name == row.name) return row.op;
  return std::nullopt;
}

const std::vector<std::string>& op_names() {
  static const std::vector<std::string> names = [] {
    std::vector<std::string> all;
    for (const auto& row : kOps) all.emplace_back(row.name);
    return all;
  }();
  return names;
}

std::string unknown_op_message(std::string_view name) {
  std::string known;
  for (const auto& op : op_names()) known += (known.empty() ? "" : ", ") + op;
  return fmt::format("unknown op \"{}\" (ops: {})", name, known);
}

}  // namespace hexapod::protocol
