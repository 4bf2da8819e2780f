#include "core/render/egl_context.hpp"

#include <EGL/egl.h>
#include <EGL/eglext.h>
#include <GLES3/gl3.h>

#include <cstring>
#include <mutex>

#include "core/common/error.hpp"
#include "core/common/log.hpp"

namespace toonstage::render {

namespace {

std::string egl_error_string() {
  const EGLint e = eglGetError();
  switch (e) {
    case EGL_SUCCESS: return "EGL_SUCCESS";
    case EGL_NOT_INITIALIZED: return "EGL_NOT_INITIALIZED";
    case EGL_BAD_ACCESS: return "EGL_BAD_ACCESS (context current on another thread?)";
    case EGL_BAD_ALLOC: return "EGL_BAD_ALLOC";
    case EGL_BAD_ATTRIBUTE: return "EGL_BAD_ATTRIBUTE";
    case EGL_BAD_CONFIG: return "EGL_BAD_CONFIG";
    case EGL_BAD_CONTEXT: return "EGL_BAD_CONTEXT";
    case EGL_BAD_DISPLAY: return "EGL_BAD_DISPLAY";
    case EGL_BAD_MATCH: return "EGL_BAD_MATCH";
    case EGL_BAD_PARAMETER: return "EGL_BAD_PARAMETER";
    case EGL_BAD_SURFACE: return "EGL_BAD_SURFACE";
    default: return "EGL error 0x" + std::to_string(e);
  }
}

bool has_extension(const char* list, const char* ext) {
  if (!list) return false;
  const std::size_t n = std::strlen(ext);
  for (const char* p = list; (p = std::strstr(p, ext)) != nullptr; p += n) {
    if ((p == list || p[-1] == ' ') && (p[n] == ' ' || p[n] == '\0')) return true;
  }
  return false;
}

// One EGL display for the process, initialised once and shared by every context: eglTerminate
// would invalidate the contexts of other threads, so it is never called while any is alive.
struct SharedDisplay {
  std::mutex mutex;
  EGLDisplay display = EGL_NO_DISPLAY;
  std::string platform;
  int users = 0;
};
SharedDisplay& shared_display() {
  static SharedDisplay d;
  return d;
}

// The GL lock (egl_context.hpp: why llvmpipe needs it). A thread holds it from binding one of
// these contexts until none is current on it any more, and while it creates or destroys one.
// t_holds_gl_lock makes taking it idempotent per thread (a context made current while another
// is, a context destroyed while another is current here).
std::mutex& gl_mutex() {
  static std::mutex m;
  return m;
}
thread_local bool t_holds_gl_lock = false;

void lock_gl() {
  if (t_holds_gl_lock) return;
  gl_mutex().lock();
  t_holds_gl_lock = true;
}

// Gives the lock back once no context is current on this thread.
void unlock_gl_if_idle() {
  if (!t_holds_gl_lock || eglGetCurrentContext() != EGL_NO_CONTEXT) return;
  t_holds_gl_lock = false;
  gl_mutex().unlock();
}

EGLDisplay open_display(std::string& platform) {
  const char* client_ext = eglQueryString(EGL_NO_DISPLAY, EGL_EXTENSIONS);
  auto get_platform_display = reinterpret_cast<PFNEGLGETPLATFORMDISPLAYEXTPROC>(
      eglGetProcAddress("eglGetPlatformDisplayEXT"));
  EGLint major = 0, minor = 0;
  if (get_platform_display && has_extension(client_ext, "EGL_MESA_platform_surfaceless")) {
    EGLDisplay d =
        get_platform_display(EGL_PLATFORM_SURFACELESS_MESA, EGL_DEFAULT_DISPLAY, nullptr);
    if (d != EGL_NO_DISPLAY && eglInitialize(d, &major, &minor)) {
      platform = "surfaceless";
      return d;
    }
  }
  auto query_devices =
      reinterpret_cast<PFNEGLQUERYDEVICESEXTPROC>(eglGetProcAddress("eglQueryDevicesEXT"));
  if (get_platform_display && query_devices &&
      has_extension(client_ext, "EGL_EXT_platform_device")) {
    EGLDeviceEXT devices[8];
    EGLint count = 0;
    if (query_devices(8, devices, &count)) {
      for (EGLint i = 0; i < count; ++i) {
        EGLDisplay d = get_platform_display(EGL_PLATFORM_DEVICE_EXT, devices[i], nullptr);
        if (d != EGL_NO_DISPLAY && eglInitialize(d, &major, &minor)) {
          platform = "device";
          return d;
        }
      }
    }
  }
  EGLDisplay d = eglGetDisplay(EGL_DEFAULT_DISPLAY);
  if (d != EGL_NO_DISPLAY && eglInitialize(d, &major, &minor)) {
    platform = "default";
    return d;
  }
  throw Error("render: no EGL display (tried surfaceless, device and default platforms): " +
              egl_error_string());
}

}  // namespace

EglContext::EglContext() {
  auto& shared = shared_display();
  {
    std::lock_guard lock(shared.mutex);
    if (shared.display == EGL_NO_DISPLAY) shared.display = open_display(shared.platform);
    ++shared.users;
    display_ = shared.display;
    platform_ = shared.platform;
  }
  lock_gl();  // held on return, with the context current (released by release())
  try {
    if (!eglBindAPI(EGL_OPENGL_ES_API))
      throw Error("render: eglBindAPI(GLES): " + egl_error_string());
    const EGLint config_attrs[] = {EGL_SURFACE_TYPE,
                                   EGL_PBUFFER_BIT,
                                   EGL_RENDERABLE_TYPE,
                                   EGL_OPENGL_ES3_BIT,
                                   EGL_RED_SIZE,
                                   8,
                                   EGL_GREEN_SIZE,
                                   8,
                                   EGL_BLUE_SIZE,
                                   8,
                                   EGL_NONE};
    EGLConfig config = nullptr;
    EGLint n = 0;
    if (!eglChooseConfig(display_, config_attrs, &config, 1, &n) || n < 1)
      throw Error("render: no EGL config with OpenGL ES 3 and pbuffers: " + egl_error_string());
    const EGLint ctx_attrs[] = {EGL_CONTEXT_MAJOR_VERSION, 3, EGL_CONTEXT_MINOR_VERSION, 0,
                                EGL_NONE};
    context_ = eglCreateContext(display_, config, EGL_NO_CONTEXT, ctx_attrs);
    if (context_ == EGL_NO_CONTEXT)
      throw Error("render: cannot create an OpenGL ES 3 context: " + egl_error_string());
    const char* ext = eglQueryString(display_, EGL_EXTENSIONS);
    if (!has_extension(ext, "EGL_KHR_surfaceless_context")) {
      const EGLint pb_attrs[] = {EGL_WIDTH, 1, EGL_HEIGHT, 1, EGL_NONE};
      pbuffer_ = eglCreatePbufferSurface(display_, config, pb_attrs);
      if (pbuffer_ == EGL_NO_SURFACE)
        throw Error("render: cannot create a pbuffer: " + egl_error_string());
    }
    make_current();
    renderer_ = reinterpret_cast<const char*>(glGetString(GL_RENDERER));
    version_ = reinterpret_cast<const char*>(glGetString(GL_VERSION));
    log::get("render")->debug("EGL {} context: {} / {}", platform_, renderer_, version_);
  } catch (...) {
    if (context_ && eglGetCurrentContext() == context_)
      eglMakeCurrent(display_, EGL_NO_SURFACE, EGL_NO_SURFACE, EGL_NO_CONTEXT);
    if (context_) eglDestroyContext(display_, context_);
    if (pbuffer_) eglDestroySurface(display_, pbuffer_);
    unlock_gl_if_idle();
    std::lock_guard lock(shared.mutex);
    --shared.users;
    throw;
  }
}

EglContext::~EglContext() {
  lock_gl();  // destroying a context frees its scenes, which other contexts' maps walk
  if (eglGetCurrentContext() == context_) {
    eglMakeCurrent(display_, EGL_NO_SURFACE, EGL_NO_SURFACE, EGL_NO_CONTEXT);
  }
  eglDestroyContext(display_, context_);
  if (pbuffer_) eglDestroySurface(display_, pbuffer_);
  unlock_gl_if_idle();
  auto& shared = shared_display();
  std::lock_guard lock(shared.mutex);
  --shared.users;
}

void EglContext::make_current() {
  if (eglGetCurrentContext() == context_) return;
  lock_gl();
  if (!eglMakeCurrent(display_, pbuffer_ ? pbuffer_ : EGL_NO_SURFACE,
                      pbuffer_ ? pbuffer_ : EGL_NO_SURFACE, context_)) {
    const std::string error = egl_error_string();
    unlock_gl_if_idle();
    throw Error("render: eglMakeCurrent: " + error);
  }
}

void EglContext::release() {
  if (eglGetCurrentContext() != context_) return;
  eglMakeCurrent(display_, EGL_NO_SURFACE, EGL_NO_SURFACE, EGL_NO_CONTEXT);  // flushes: locked
  unlock_gl_if_idle();
}

}  // namespace toonstage::render
