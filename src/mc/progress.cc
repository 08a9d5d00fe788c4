#include "mc/progress.h"

#include <unistd.h>

#include <algorithm>
#include <cmath>
#include <string>

namespace usvdmpc {

namespace {

// "1h02m", "3m07s", "12s": an ETA needs no more precision than that.
std::string FormatDuration(double seconds) {
  if (!std::isfinite(seconds) || seconds < 0) return "?";
  const long long s = std::llround(seconds);
  char text[32];
  if (s >= 3600) {
    std::snprintf(text, sizeof text, "%lldh%02lldm", s / 3600, (s % 3600) / 60);
  } else if (s >= 60) {
    std::snprintf(text, sizeof text, "%lldm%02llds", s / 60, s % 60);
  } else {
    std::snprintf(text, sizeof text, "%llds", s);
  }
  return text;
}

}  // namespace

ProgressReporter::Mode ProgressReporter::ModeFor(bool enabled, std::FILE* stream) {
  if (!enabled) return Mode::kNone;
  return ::isatty(::fileno(stream)) ? Mode::kTerminal : Mode::kLines;
}

ProgressReporter::ProgressReporter(long long total, Mode mode, std::FILE* stream)
    : total_(total),
      mode_(mode),
      stream_(stream),
      start_(std::chrono::steady_clock::now()),
      interval_ns_(mode == Mode::kTerminal ? 100'000'000 : 5'000'000'000),
      next_draw_ns_(interval_ns_) {
  if (mode_ == Mode::kTerminal) Draw(0, false);
}

ProgressReporter::~ProgressReporter() { Finish(); }

int64_t ProgressReporter::NowNs() const {
  return std::chrono::duration_cast<std::chrono::nanoseconds>(std::chrono::steady_clock::now() -
                                                              start_)
      .count();
}

void ProgressReporter::Done() {
  const long long done = done_.fetch_add(1, std::memory_order_relaxed) + 1;
  if (mode_ == Mode::kNone) return;
  const int64_t now = NowNs();
  int64_t due = next_draw_ns_.load(std::memory_order_relaxed);
  if (now < due) return;
  // Whoever moves the deadline draws; the others carry on computing.
  if (next_draw_ns_.compare_exchange_strong(due, now + interval_ns_)) Draw(done, false);
}

void ProgressReporter::Finish() {
  if (mode_ == Mode::kNone || finished_.exchange(true)) return;
  Draw(done_.load(), true);
}

void ProgressReporter::Draw(long long done, bool final) {
  const double elapsed = static_cast<double>(NowNs()) * 1e-9;
  const double rate = elapsed > 0 ? static_cast<double>(done) / elapsed : 0.0;
  const double eta = rate > 0 ? static_cast<double>(total_ - done) / rate : NAN;
  const double fraction = total_ > 0 ? static_cast<double>(done) / static_cast<double>(total_) : 1;
  if (mode_ == Mode::kTerminal) {
    constexpr int kWidth = 30;
    const int filled = std::clamp(static_cast<int>(fraction * kWidth), 0, kWidth);
    const std::string bar = std::string(static_cast<size_t>(filled), '#') +
                            std::string(static_cast<size_t>(kWidth - filled), '.');
    std::fprintf(stream_, "\r[%s] %lld/%lld  %.1f trials/s  %s %s\033[K", bar.c_str(), done, total_,
                 rate, final ? "elapsed" : "ETA", FormatDuration(final ? elapsed : eta).c_str());
    if (final) std::fputc('\n', stream_);
  } else {
    std::fprintf(stream_, "progress: %lld/%lld trials (%.0f%%), %.1f trials/s, %s %s\n", done,
                 total_, 100.0 * fraction, rate, final ? "elapsed" : "ETA",
                 FormatDuration(final ? elapsed : eta).c_str());
  }
  std::fflush(stream_);
}

}  // namespace usvdmpc
