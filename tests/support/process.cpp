#include "support/process.h"

#include <cerrno>
#include <csignal>
#include <cstdio>
#include <fcntl.h>
#include <fstream>
#include <sstream>
#include <sys/wait.h>
#include <thread>
#include <unistd.h>

namespace fs = std::filesystem;

namespace speculum::test {

namespace {

/// In the child: redirects stdout and stderr to `log_file`, changes to `cwd`, and execs.
[[noreturn]] void exec_child(const fs::path &program, const std::vector<std::string> &args,
                             const fs::path &log_file, const fs::path &cwd) {
    const int fd = open(log_file.c_str(), O_WRONLY | O_CREAT | O_TRUNC, 0644);
    if (fd >= 0) {
        dup2(fd, 1);
        dup2(fd, 2);
        close(fd);
    }
    if (!cwd.empty() && chdir(cwd.c_str()) != 0) _exit(126);
    std::vector<char *> argv;
    const std::string prog = program.string();
    argv.push_back(const_cast<char *>(prog.c_str()));
    for (const auto &a : args) argv.push_back(const_cast<char *>(a.c_str()));
    argv.push_back(nullptr);
    execv(prog.c_str(), argv.data());
    _exit(127);
}

fs::path fresh_log_path() {
    static int counter = 0;
    return fs::temp_directory_path() /
           ("speculum-proc-" + std::to_string(getpid()) + "-" + std::to_string(counter++) + ".log");
}

} // namespace

pid_t start_process(const fs::path &program, const std::vector<std::string> &args,
                    const fs::path &log_file) {
    const pid_t pid = fork();
    if (pid == 0) exec_child(program, args, log_file, {});
    return pid;
}

ProcessResult run_process(const fs::path &program, const std::vector<std::string> &args,
                          std::chrono::duration<double> timeout, const fs::path &cwd) {
    ProcessResult r;
    const fs::path log = fresh_log_path();
    const pid_t pid = fork();
    if (pid < 0) {
        r.output = "fork failed";
        return r;
    }
    if (pid == 0) exec_child(program, args, log, cwd);

    // --- Wait, polling, until the child ends or the time limit passes -----------------------
    const auto deadline = std::chrono::steady_clock::now() + timeout;
    int st = 0;
    while (true) {
        const pid_t w = waitpid(pid, &st, WNOHANG);
        if (w == pid) break;
        if (w < 0 && errno != EINTR) break;
        if (std::chrono::steady_clock::now() > deadline) {
            kill(pid, SIGKILL);
            waitpid(pid, &st, 0);
            r.timed_out = true;
            break;
        }
        std::this_thread::sleep_for(std::chrono::milliseconds(5));
    }
    if (WIFEXITED(st)) r.status = WEXITSTATUS(st);
    if (WIFSIGNALED(st)) r.signal = WTERMSIG(st);
    std::ifstream in(log, std::ios::binary);
    std::ostringstream ss;
    ss << in.rdbuf();
    r.output = ss.str();
    std::error_code ec;
    fs::remove(log, ec);
    return r;
}

} // namespace speculum::test
