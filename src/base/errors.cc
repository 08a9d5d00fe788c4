#include "usvdmpc/base/errors.h"

#include <cstddef>
#include <string>
#include <utility>

namespace usvdmpc {

namespace {

// A message names a file, a path and what is wrong, each cut to a length
// that a terminal shows: a 200 KB key or value is not echoed back whole.
std::string FormatWhat(const std::string& file,
                       const std::string& json_path,
                       const std::string& message) {
  const std::string f = ElideForMessage(file, 300), m = ElideForMessage(message, 600);
  return json_path.empty() ? f + ": " + m : f + ": " + ElideForMessage(json_path, 160) + ": " + m;
}

}  // namespace

InputError::InputError(std::string file, std::string json_path, const std::string& message)
    : std::runtime_error(FormatWhat(file, json_path, message)),
      file_(std::move(file)),
      json_path_(std::move(json_path)),
      message_(message) {}

std::string ElideForMessage(const std::string& text, std::size_t max_bytes) {
  if (text.size() <= max_bytes) return text;
  std::size_t cut = max_bytes;
  // Not inside a UTF-8 sequence.
  while (cut > 0 && (static_cast<unsigned char>(text[cut]) & 0xC0) == 0x80) --cut;
  return text.substr(0, cut) + "...(" + std::to_string(text.size() - cut) + " more bytes)";
}

}  // namespace usvdmpc
