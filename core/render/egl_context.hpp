#pragma once
// A headless OpenGL ES 3 context through EGL: Mesa's surfaceless platform first (llvmpipe on
// build machines, the GPU's Mesa driver on a stage box), then EGL devices, then the default
// display. Rendering goes to framebuffer objects; no window system is needed.
//
// Threads: a context is current on at most one thread. make_current() binds it to the calling
// thread; a context created on one thread and used on another must first be released there
// (release()).
//
// Every context of the process shares one EGL display, i.e. one driver screen, and GL work on
// them is serialised: a thread that makes a context current holds a process-wide lock until it
// releases it (or destroys it), and a second thread's make_current() waits for that. Mesa's
// llvmpipe (22.3, Debian 12) is not safe otherwise: a buffer or texture map in one context
// (glBufferData, glTexImage2D, glReadPixels) walks the binned scenes of every context of the
// screen (llvmpipe_flush_resource -> lp_scene_is_resource_referenced) without their owners'
// locks, while the owning thread, drawing, appends to those lists or frees them when it recycles
// a scene; the walker then follows freed scene memory and faults (the daemon's sim-camN
// segfault in swrast_dri.so). llvmpipe rasterises the scenes of all contexts on one shared set
// of threads anyway, so the lock costs little parallelism. Keep the current span short (bind,
// issue the GL calls, release) and never let a thread exit with a context current.
//
// Lock order: the GL lock is outermost. Mesa, and LLVM's JIT compiling shaders inside our GL
// calls, take their own mutexes under it and never call back into toonstage, so no thread can
// wait for it while holding one of theirs. Do not take it from a callback a driver calls (e.g.
// a GL debug callback), nor while holding a lock a GL-calling thread may want.
#include <string>

namespace toonstage::render {

class EglContext {
 public:
  // Throws toonstage::Error (with the EGL error) if no display or GLES 3 context is available.
  EglContext();
  ~EglContext();
  EglContext(const EglContext&) = delete;
  EglContext& operator=(const EglContext&) = delete;

  // Binds the context to the calling thread if it is not already, first waiting for the
  // process-wide GL lock unless this thread holds it (another of these contexts is current
  // here: that one is unbound, as eglMakeCurrent does). A context current on another thread is
  // thus waited for, not refused. Throws toonstage::Error if EGL refuses. The constructor
  // returns with the context current on the calling thread (and the lock held).
  void make_current();
  // Unbinds it from the calling thread and gives the GL lock back (a no-op when it is not
  // current here).
  void release();

  const std::string& renderer() const { return renderer_; }  // GL_RENDERER, e.g. "llvmpipe ..."
  const std::string& version() const { return version_; }    // GL_VERSION
  const std::string& platform() const { return platform_; }  // which EGL platform was used

 private:
  void* display_ = nullptr;
  void* context_ = nullptr;
  void* pbuffer_ = nullptr;  // only if the driver lacks surfaceless contexts
  std::string renderer_, version_, platform_;
};

}  // namespace toonstage::render
