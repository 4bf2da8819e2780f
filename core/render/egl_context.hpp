#pragma once
// A headless OpenGL ES 3 context through EGL: Mesa's surfaceless platform first (llvmpipe on
// build machines, the GPU's Mesa driver on a stage box), then EGL devices, then the default
// display. Rendering goes to framebuffer objects; no window system is needed.
//
// Threads: a context is current on at most one thread. make_current() binds it to the calling
// thread; a context created on one thread and used on another must first be released there
// (release()). Several contexts on several threads render concurrently.
#include <string>

namespace toonstage::render {

class EglContext {
 public:
  // Throws toonstage::Error (with the EGL error) if no display or GLES 3 context is available.
  EglContext();
  ~EglContext();
  EglContext(const EglContext&) = delete;
  EglContext& operator=(const EglContext&) = delete;

  // Binds the context to the calling thread if it is not already; throws if it is current on
  // another thread.
  void make_current();
  // Unbinds it from the calling thread (a no-op when it is not current here).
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
