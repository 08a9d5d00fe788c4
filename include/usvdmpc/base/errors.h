// Bad input, named: every reader of the tool reports a file that it refuses
// as an InputError with the file and the JSON path (e.g. "faults[0].link").
#pragma once

#include <cstddef>
#include <stdexcept>
#include <string>

namespace usvdmpc {

// Bad input: the CLI maps it to exit status 2.
class InputError : public std::runtime_error {
 public:
  InputError(std::string file, std::string json_path, const std::string& message);
  const std::string& file() const { return file_; }
  const std::string& json_path() const { return json_path_; }
  const std::string& message() const { return message_; }

 private:
  std::string file_, json_path_, message_;
};

// `text` cut to at most about `max_bytes` for a message: the start, "...",
// and how many bytes were left out (a 200 KB key is not echoed back whole).
std::string ElideForMessage(const std::string& text, std::size_t max_bytes = 120);

}  // namespace usvdmpc
