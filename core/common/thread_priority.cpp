#include "core/common/thread_priority.hpp"

#include <sys/resource.h>
#include <sys/syscall.h>
#include <unistd.h>

namespace toonstage {

bool set_thread_niceness(int nice) {
  // PRIO_PROCESS with a thread id addresses that one thread on Linux.
  const auto tid = static_cast<id_t>(syscall(SYS_gettid));
  return setpriority(PRIO_PROCESS, tid, nice) == 0;
}

}  // namespace toonstage
