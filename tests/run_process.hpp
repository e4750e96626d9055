#pragma once
// The ipsph program as a child process, for the tests that signal or kill a run.

#include <fcntl.h>
#include <signal.h>
#include <sys/wait.h>
#include <unistd.h>

#include <chrono>
#include <filesystem>
#include <string>
#include <thread>
#include <vector>

namespace ipsph::testing_support {

/// `ipsph` (IPSPH_BINARY) started with `args`, its output into `log`, from the source dir.
class IpsphProcess {
 public:
  IpsphProcess(const std::vector<std::string>& args, const std::filesystem::path& log) {
    pid_ = fork();
    if (pid_ == 0) {
      const int fd = open(log.c_str(), O_WRONLY | O_CREAT | O_TRUNC, 0644);
      dup2(fd, 1);
      dup2(fd, 2);
      if (chdir(IPSPH_SOURCE_DIR) != 0) _exit(120);
      std::vector<char*> argv = {const_cast<char*>(IPSPH_BINARY)};
      for (const std::string& a : args) argv.push_back(const_cast<char*>(a.c_str()));
      argv.push_back(nullptr);
      execv(IPSPH_BINARY, argv.data());
      _exit(127);
    }
  }
  ~IpsphProcess() {
    if (pid_ > 0 && !done_) {
      kill(pid_, SIGKILL);
      wait();
    }
  }
  IpsphProcess(const IpsphProcess&) = delete;
  IpsphProcess& operator=(const IpsphProcess&) = delete;

  void signal(int signal_number) const { kill(pid_, signal_number); }

  /// Waits for the end; the exit status, or 128 + the signal that ended it.
  int wait() {
    int status = 0;
    waitpid(pid_, &status, 0);
    done_ = true;
    return WIFEXITED(status) ? WEXITSTATUS(status) : 128 + WTERMSIG(status);
  }

  /// True once `path` exists (polled every 10 ms, at most `timeout` seconds).
  static bool wait_for(const std::filesystem::path& path, double timeout) {
    const auto start = std::chrono::steady_clock::now();
    while (!std::filesystem::exists(path)) {
      if (std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count() > timeout)
        return false;
      std::this_thread::sleep_for(std::chrono::milliseconds(10));
    }
    return true;
  }

 private:
  pid_t pid_ = -1;
  bool done_ = false;
};

}  // namespace ipsph::testing_support
