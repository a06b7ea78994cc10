#include "learn/common/progress.h"

#include <unistd.h>

#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <utility>

namespace arapd::learn {
namespace {

constexpr int kBarWidth = 20;  // keeps the whole line within 80 columns for short labels

double steady_seconds() {
  using namespace std::chrono;
  return duration<double>(steady_clock::now().time_since_epoch()).count();
}

// Fewer digits as the rate grows: "3.25", "48.1", "1234".
std::string format_rate(double per_second) {
  if (!std::isfinite(per_second) || per_second < 0) return "--";
  char buffer[64];
  const char* format = per_second >= 100 ? "%.0f" : per_second >= 10 ? "%.1f" : "%.2f";
  std::snprintf(buffer, sizeof buffer, format, per_second);
  return buffer;
}

std::string format_loss(double loss) {
  char buffer[64];
  std::snprintf(buffer, sizeof buffer, "%.6g", loss);
  return buffer;
}

}  // namespace

bool stdout_is_terminal() {
  return isatty(STDOUT_FILENO) == 1;
}

std::string format_duration(double seconds) {
  if (!std::isfinite(seconds) || seconds < 0) return "--";
  const long long total = std::llround(seconds);
  char buffer[64];
  if (total < 60) {
    std::snprintf(buffer, sizeof buffer, "%llds", total);
  } else if (total < 3600) {
    std::snprintf(buffer, sizeof buffer, "%lldm%02llds", total / 60, total % 60);
  } else {
    std::snprintf(buffer, sizeof buffer, "%lldh%02lldm", total / 3600, total % 3600 / 60);
  }
  return buffer;
}

Progress::Progress(std::string label, int total_epochs, int first_epoch, std::string unit,
                   std::ostream& out, bool terminal, double plain_interval_seconds, Clock clock)
    : label_(std::move(label)),
      total_epochs_(total_epochs),
      first_epoch_(first_epoch),
      unit_(std::move(unit)),
      out_(out),
      terminal_(terminal),
      plain_interval_seconds_(plain_interval_seconds),
      clock_(clock ? std::move(clock) : Clock(steady_seconds)),
      epochs_done_(first_epoch) {}

Progress::~Progress() {
  // Not finish(): a stage left by an exception did not finish, so no summary line.
  if (!finished_ && terminal_ && drawn_width_ > 0) out_ << '\n' << std::flush;
}

std::string Progress::status_line() const {
  const double rate = seconds_ > 0 ? items_ / seconds_ : -1.0;
  const int remaining = std::max(0, total_epochs_ - epochs_done_);
  const double eta = updates_ > 0 && seconds_ > 0 ? remaining * (seconds_ / updates_) : -1.0;
  return "epoch " + std::to_string(epochs_done_) + "/" + std::to_string(total_epochs_) + "  loss " +
         format_loss(loss_) + "  " + format_rate(rate) + " " + unit_ + "/s  ETA " +
         format_duration(eta);
}

void Progress::emit_plain() {
  out_ << label_ << ": " << status_line() << '\n' << std::flush;
  printed_last_ = true;
  last_print_ = clock_();
}

void Progress::update(int epochs_done, double loss, double items, double seconds) {
  epochs_done_ = epochs_done;
  loss_ = loss;
  ++updates_;
  items_ += items;
  seconds_ += seconds;

  if (terminal_) {
    const double fraction =
        total_epochs_ > 0 ? std::clamp(double(epochs_done_) / total_epochs_, 0.0, 1.0) : 1.0;
    const int filled = static_cast<int>(std::floor(fraction * kBarWidth));
    std::string line = label_ + " [" + std::string(filled, '#') +
                       std::string(kBarWidth - filled, '.') + "] " + status_line();
    // Blank out what is left of a longer previous line (e.g. a shorter ETA).
    const std::size_t width = line.size();
    if (width < drawn_width_) line += std::string(drawn_width_ - width, ' ');
    out_ << '\r' << line << std::flush;
    drawn_width_ = width;
    return;
  }

  // The first line comes at once, so a long run shows its rate early; then at most one line per
  // interval, and always the last epoch.
  printed_last_ = false;
  const bool first = updates_ == 1;
  const bool last = epochs_done_ >= total_epochs_;
  if (first || last || clock_() - last_print_ >= plain_interval_seconds_) emit_plain();
}

void Progress::finish() {
  if (finished_) return;
  finished_ = true;
  if (terminal_) {
    if (drawn_width_ > 0) out_ << '\n' << std::flush;
    return;
  }
  if (!printed_last_) emit_plain();
  const int trained = epochs_done_ - first_epoch_;
  out_ << label_ << ": done, " << trained << (trained == 1 ? " epoch" : " epochs") << " in "
       << format_duration(seconds_);
  if (updates_ > 0) out_ << ", final loss " << format_loss(loss_);
  out_ << '\n' << std::flush;
}

}  // namespace arapd::learn
