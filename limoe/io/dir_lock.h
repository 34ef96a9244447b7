// One process per work folder (docs/reliability.md section 5): an exclusive flock on
// <folder>/.lock, which holds the owner's pid and start time. The kernel drops the lock when the
// owner exits however it ends (kill -9 included), so a stale .lock file never blocks a later run.
// Not for: locking between threads of one process (each DirLock is its own open file).
#pragma once

#include <string>

namespace limoe::io {

class DirLock {
 public:
  // Creates `folder` if needed and takes the lock; throws naming the folder and the owner's pid
  // when another process holds it. `what` names the user of the folder in that message.
  DirLock(const std::string& folder, const std::string& what);
  ~DirLock();
  DirLock(const DirLock&) = delete;
  DirLock& operator=(const DirLock&) = delete;

  const std::string& path() const { return path_; }

 private:
  std::string path_;
  int fd_ = -1;
};

}  // namespace limoe::io
