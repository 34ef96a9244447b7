// ConsoleLog: std::cout / std::cerr tee into a line-cleaned, size-capped text file.
#include "limoe/io/console_log.h"

#include <filesystem>
#include <iostream>
#include <stdexcept>

#include "limoe/io/error_text.h"

namespace limoe::io {

// Forwards every character to the console's buffer; the file gets finished lines only.
class ConsoleLog::Tee : public std::streambuf {
 public:
  Tee(std::streambuf* console, std::ofstream* file, size_t* written, size_t max_bytes)
      : console_(console), file_(file), written_(written), max_(max_bytes) {}
  ~Tee() override { finish_line(); }

  void finish_line() {
    if (!line_.empty()) emit(line_ + "\n");
    line_.clear();
  }

 protected:
  int overflow(int ch) override {
    if (ch == traits_type::eof()) return traits_type::not_eof(ch);
    if (console_->sputc(static_cast<char>(ch)) == traits_type::eof()) return traits_type::eof();
    take(static_cast<char>(ch));
    return ch;
  }
  std::streamsize xsputn(const char* s, std::streamsize n) override {
    const std::streamsize done = console_->sputn(s, n);
    for (std::streamsize i = 0; i < done; ++i) take(s[i]);
    return done;
  }
  int sync() override {
    file_->flush();
    return console_->pubsync();
  }

 private:
  void take(char c) {
    if (escape_) {  // CSI sequence "\033[" ... final byte in '@'..'~'
      if (c != '[' && c >= '@' && c <= '~') escape_ = false;
      return;
    }
    if (c == '\033') {
      escape_ = true;
    } else if (c == '\r') {
      line_.clear();  // the line is being redrawn: only its last state counts
    } else if (c == '\n') {
      emit(line_ + "\n");
      line_.clear();
    } else {
      line_ += c;
    }
  }
  void emit(const std::string& text) {
    if (*written_ >= max_) return;
    if (*written_ + text.size() > max_) {
      *file_ << "# console.log cut at " << max_ << " bytes\n";
      *written_ = max_;
    } else {
      *file_ << text;
      *written_ += text.size();
    }
    file_->flush();
  }

  std::streambuf* console_;
  std::ofstream* file_;
  size_t* written_;
  size_t max_;
  std::string line_;
  bool escape_ = false;
};

namespace {
size_t g_console_log_written = 0;  // shared by both tees of the one live ConsoleLog
}  // namespace

ConsoleLog::ConsoleLog(const std::string& path, const std::string& header, size_t max_bytes) {
  std::error_code ec;
  const auto parent = std::filesystem::path(path).parent_path();
  if (!parent.empty()) std::filesystem::create_directories(parent, ec);
  file_.open(path, std::ios::app);
  if (!file_) throw std::runtime_error(path + ": cannot open the console log for writing");
  g_console_log_written = 0;
  file_ << "# " << header << "\n" << std::flush;
  std::cout.flush();
  std::cerr.flush();
  old_out_ = std::cout.rdbuf();
  old_err_ = std::cerr.rdbuf();
  out_tee_ = std::make_unique<Tee>(old_out_, &file_, &g_console_log_written, max_bytes);
  err_tee_ = std::make_unique<Tee>(old_err_, &file_, &g_console_log_written, max_bytes);
  std::cout.rdbuf(out_tee_.get());
  std::cerr.rdbuf(err_tee_.get());
}

void ConsoleLog::record_error(const std::string& message) {
  std::cout.flush();
  std::cerr.flush();
  out_tee_->finish_line();
  err_tee_->finish_line();
  file_ << "error: " << clean_error_text(message) << "\n" << std::flush;
}

ConsoleLog::~ConsoleLog() {
  std::cout.flush();
  std::cerr.flush();
  std::cout.rdbuf(old_out_);
  std::cerr.rdbuf(old_err_);
  out_tee_->finish_line();
  err_tee_->finish_line();
}

}  // namespace limoe::io
