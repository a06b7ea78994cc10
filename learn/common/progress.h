#pragma once
// Progress of a training stage (DESIGN.md section 6: progress bars with rate and ETA on a
// terminal, plain lines otherwise). On a terminal one line is redrawn with '\r' after every epoch;
// into a file or a pipe (CI logs, nohup) a full line is printed at most every
// plain_interval_seconds, so that a long run does not flood its log, and always for the last
// epoch. The metrics themselves go to RUN/log.jsonl (learn/common/json_log.h); this is only for
// people.

#include <cstddef>
#include <functional>
#include <ostream>
#include <string>

namespace arapd::learn {

// Whether standard output is a terminal (isatty), i.e. whether a redrawn bar will display.
bool stdout_is_terminal();

class Progress {
 public:
  // Monotonic wall clock in seconds; injectable so that tests control the plain-mode interval.
  using Clock = std::function<double()>;

  // `label` names the stage ("stage I autoencoder"); the stage runs epochs first_epoch + 1 ..
  // total_epochs (first_epoch > 0 on a resumed run, which resumes the count, not the timing);
  // `unit` names what the rate counts ("shapes"). `out` must outlive the Progress. An empty
  // `clock` means std::chrono::steady_clock.
  Progress(std::string label, int total_epochs, int first_epoch, std::string unit,
           std::ostream& out, bool terminal, double plain_interval_seconds = 10.0,
           Clock clock = {});
  // Ends an unfinished terminal line so that a following error message starts on its own line.
  ~Progress();

  Progress(const Progress&) = delete;
  Progress& operator=(const Progress&) = delete;

  // After each epoch: `epochs_done` counted from 0 (so first_epoch + 1 after the first one), the
  // epoch's mean loss, the items it processed and the seconds it took. Rate and ETA use the means
  // over the epochs of this Progress, which are steadier than one epoch's.
  void update(int epochs_done, double loss, double items, double seconds);

  // Terminal: ends the bar's line. Plain: prints the last state if the interval suppressed it,
  // then a summary line. Further calls do nothing.
  void finish();

 private:
  std::string status_line() const;  // "epoch i/N  loss L  R unit/s  ETA T" of the last update
  void emit_plain();

  std::string label_;
  int total_epochs_;
  int first_epoch_;
  std::string unit_;
  std::ostream& out_;
  bool terminal_;
  double plain_interval_seconds_;
  Clock clock_;

  int epochs_done_ = 0;          // as last reported
  double loss_ = 0.0;            // of the last reported epoch
  int updates_ = 0;              // epochs reported to this Progress
  double items_ = 0.0;           // summed over the reported epochs
  double seconds_ = 0.0;         // summed over the reported epochs
  bool printed_last_ = true;     // plain mode: the last update has been printed
  double last_print_ = 0.0;      // plain mode: clock time of the last printed line
  std::size_t drawn_width_ = 0;  // terminal mode: length of the line on screen, 0 = none
  bool finished_ = false;
};

// "42s", "1m05s", "2h03m": a duration for people; "--" for a negative or non-finite one.
std::string format_duration(double seconds);

}  // namespace arapd::learn
