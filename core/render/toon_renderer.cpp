#include "core/render/toon_renderer.hpp"

#include <GLES3/gl3.h>
#include <opencv2/imgproc.hpp>

#include <array>
#include <cmath>
#include <limits>
#include <optional>
#include <vector>

#include "core/common/error.hpp"
#include "core/common/log.hpp"
#include "core/render/egl_context.hpp"
#include "core/render/outline_edges.hpp"

namespace toonstage::render {

namespace {

// ---- shaders --------------------------------------------------------------------------------

// Shared vertex stage: OpenCV projection (K, R, t and the 12-coefficient distortion model of
// cv::projectPoints) per vertex. Image row v goes to NDC y = 2(v+0.5)/H - 1 *without* a flip, so
// glReadPixels returns rows top-down as OpenCV stores them. With ENCODE_COLOUR defined the
// colour is sRGB-encoded here, per vertex, and interpolated encoded (the toon pass: a pow per
// vertex instead of per pixel, about 1 ms of a 720p frame on llvmpipe); without it, linear.
constexpr const char* kVertexShader = R"(
layout(location = 0) in vec3 a_pos;
layout(location = 1) in vec3 a_nrm;
layout(location = 2) in vec3 a_col;
uniform mat3 u_R;
uniform vec3 u_t;
uniform vec4 u_k;
uniform vec2 u_size;
uniform vec2 u_nf;
uniform int u_distorted;
uniform float u_d[12];
out vec3 v_nrm;
out vec3 v_col;
out vec3 v_cam;
void main() {
  vec3 Y = u_R * a_pos + u_t;
  v_cam = Y;
  v_nrm = a_nrm;
#ifdef ENCODE_COLOUR
  v_col = srgb(a_col);
#else
  v_col = a_col;
#endif
  float z = Y.z;
  vec2 clip_xy;
  if (u_distorted != 0 && z > 0.5 * u_nf.x) {
    vec2 x = Y.xy / z;
    float r2 = dot(x, x);
    float r4 = r2 * r2;
    float r6 = r4 * r2;
    float radial = (1.0 + u_d[0] * r2 + u_d[1] * r4 + u_d[4] * r6) /
                   (1.0 + u_d[5] * r2 + u_d[6] * r4 + u_d[7] * r6);
    vec2 xd;
    xd.x = x.x * radial + 2.0 * u_d[2] * x.x * x.y + u_d[3] * (r2 + 2.0 * x.x * x.x) +
           u_d[8] * r2 + u_d[9] * r4;
    xd.y = x.y * radial + u_d[2] * (r2 + 2.0 * x.y * x.y) + 2.0 * u_d[3] * x.x * x.y +
           u_d[10] * r2 + u_d[11] * r4;
    vec2 pix = u_k.xy * xd + u_k.zw;
    clip_xy = (2.0 * (pix + 0.5) / u_size - 1.0) * z;
  } else {
    clip_xy = (2.0 * u_k.xy / u_size) * Y.xy + (2.0 * (u_k.zw + 0.5) / u_size - 1.0) * z;
  }
  float n = u_nf.x;
  float f = u_nf.y;
  gl_Position = vec4(clip_xy, (f + n) / (f - n) * z - 2.0 * f * n / (f - n), z);
}
)";

constexpr const char* kSrgb = R"(
vec3 srgb(vec3 c) {
  c = clamp(c, 0.0, 1.0);
  return mix(12.92 * c, 1.055 * pow(c, vec3(1.0 / 2.4)) - 0.055, step(vec3(0.0031308), c));
}
)";

// Geometry pass of the toon render: tau straight into the output over the background
// (attachment 0, BGRA bytes, alpha 1 = figure), the facet normal and camera depth into
// attachment 1 for the outline pass.
constexpr const char* kToonFragment = R"(
in vec3 v_nrm;
in vec3 v_col;
in vec3 v_cam;
uniform vec3 u_light;
uniform highp sampler2D u_toon;
uniform int u_levels;
uniform float u_beta;
layout(location = 0) out vec4 o_colour;
layout(location = 1) out vec4 o_geom;
void main() {
  vec3 n = normalize(v_nrm);
  float d = clamp(dot(n, u_light), 0.0, 1.0);
  int k = min(int(d * float(u_levels)), u_levels - 1);
  vec3 toon = texelFetch(u_toon, ivec2(k, 0), 0).rgb;
  vec3 tau = (1.0 - u_beta) * toon + u_beta * v_col;
  o_colour = vec4(tau.bgr, 1.0);
  vec3 fn = cross(dFdx(v_cam), dFdy(v_cam));
  float len = length(fn);
  o_geom = vec4(len > 0.0 ? fn / len : vec3(0.0, 0.0, -1.0), v_cam.z);
}
)";

// Outline: a pixel is outline when one of the tap offsets (4 axis taps at the outline radius;
// diagonals from radius 2, a half-radius ring from radius 3: the fewest that leave no gaps, as
// each tap is a texture fetch per pixel on llvmpipe) disagrees on coverage, jumps in depth or
// turns the facet normal past the crease angle; other pixels keep the figure or background.
// Drawn over bands around the candidate mesh edges, or over the figure's screen box (scissor).
constexpr const char* kOutlineFragment = R"(
uniform highp sampler2D u_geom;
uniform ivec2 u_taps[16];
uniform int u_tap_count;
uniform float u_cos_crease;
uniform float u_depth_jump;
uniform vec3 u_outline;
out vec4 o;
void main() {
  ivec2 p = ivec2(gl_FragCoord.xy);
  ivec2 last = textureSize(u_geom, 0) - 1;
  vec4 c = texelFetch(u_geom, p, 0);
  bool in_c = c.w > 0.0;
  bool edge = false;
  for (int i = 0; i < u_tap_count; ++i) {
    vec4 g = texelFetch(u_geom, clamp(p + u_taps[i], ivec2(0), last), 0);
    bool in_g = g.w > 0.0;
    if (in_c != in_g || (in_c && (abs(g.w - c.w) > u_depth_jump * min(g.w, c.w) ||
                                  dot(g.xyz, c.xyz) < u_cos_crease))) {
      edge = true;
      break;
    }
  }
  if (!edge) discard;
  o = vec4(u_outline, 1.0);
}
)";

constexpr const char* kColourFragment = R"(
in vec3 v_nrm;
in vec3 v_col;
in vec3 v_cam;
uniform vec3 u_light;
uniform float u_shading;
uniform float u_ambient;
out vec4 o;
void main() {
  float lambert = max(dot(normalize(v_nrm), u_light), 0.0);
  float light = mix(1.0, u_ambient + (1.0 - u_ambient) * lambert, u_shading);
  o = vec4(srgb(v_col * light).bgr, 1.0);
}
)";

constexpr const char* kDepthFragment = R"(
in vec3 v_nrm;
in vec3 v_col;
in vec3 v_cam;
out vec4 o;
void main() { o = vec4(v_cam.z, 0.0, 0.0, 1.0); }
)";

// Full-screen triangle for the screen-space passes; the background pass samples the frame.
constexpr const char* kScreenVertex = R"(#version 300 es
out vec2 v_uv;
void main() {
  vec2 p = vec2(gl_VertexID == 1 ? 3.0 : -1.0, gl_VertexID == 2 ? 3.0 : -1.0);
  v_uv = 0.5 * (p + 1.0);
  gl_Position = vec4(p, 0.0, 1.0);
}
)";

// Bands around the outline's candidate edges, given in output pixels (OpenCV convention: the
// centre of pixel (u, v) at (u, v)).
constexpr const char* kBandVertex = R"(#version 300 es
layout(location = 0) in vec2 a_px;
uniform vec2 u_size;
void main() { gl_Position = vec4(2.0 * (a_px + 0.5) / u_size - 1.0, 0.0, 1.0); }
)";

constexpr const char* kBackgroundFragment = R"(
in vec2 v_uv;
uniform sampler2D u_image;
out vec4 o;
void main() { o = vec4(texture(u_image, v_uv).rgb, 0.0); }
)";

std::string vertex_source(bool encode_colour) {
  return std::string("#version 300 es\n") + (encode_colour ? "#define ENCODE_COLOUR\n" : "") +
         kSrgb + kVertexShader;
}

std::string fragment_source(const char* body) {
  return std::string("#version 300 es\nprecision highp float;\nprecision highp int;\n") + kSrgb +
         body;
}

GLuint compile(GLenum type, const std::string& src) {
  GLuint s = glCreateShader(type);
  const char* p = src.c_str();
  glShaderSource(s, 1, &p, nullptr);
  glCompileShader(s);
  GLint ok = 0;
  glGetShaderiv(s, GL_COMPILE_STATUS, &ok);
  if (!ok) {
    char logbuf[2048];
    glGetShaderInfoLog(s, sizeof logbuf, nullptr, logbuf);
    glDeleteShader(s);
    throw Error(std::string("render: shader compile failed: ") + logbuf);
  }
  return s;
}

GLuint link(const std::string& vs, const std::string& fs) {
  GLuint v = compile(GL_VERTEX_SHADER, vs);
  GLuint f = compile(GL_FRAGMENT_SHADER, fs);
  GLuint p = glCreateProgram();
  glAttachShader(p, v);
  glAttachShader(p, f);
  glLinkProgram(p);
  glDeleteShader(v);
  glDeleteShader(f);
  GLint ok = 0;
  glGetProgramiv(p, GL_LINK_STATUS, &ok);
  if (!ok) {
    char logbuf[2048];
    glGetProgramInfoLog(p, sizeof logbuf, nullptr, logbuf);
    glDeleteProgram(p);
    throw Error(std::string("render: program link failed: ") + logbuf);
  }
  return p;
}

void check_gl(const char* where) {
  const GLenum e = glGetError();
  if (e != GL_NO_ERROR)
    throw Error(std::string("render: GL error 0x") + std::to_string(e) + " in " + where);
}

GLuint make_texture(GLenum internal, int w, int h, GLenum format, GLenum type) {
  GLuint t = 0;
  glGenTextures(1, &t);
  glBindTexture(GL_TEXTURE_2D, t);
  glTexImage2D(GL_TEXTURE_2D, 0, static_cast<GLint>(internal), w, h, 0, format, type, nullptr);
  glTexParameteri(GL_TEXTURE_2D, GL_TEXTURE_MIN_FILTER, GL_NEAREST);
  glTexParameteri(GL_TEXTURE_2D, GL_TEXTURE_MAG_FILTER, GL_NEAREST);
  glTexParameteri(GL_TEXTURE_2D, GL_TEXTURE_WRAP_S, GL_CLAMP_TO_EDGE);
  glTexParameteri(GL_TEXTURE_2D, GL_TEXTURE_WRAP_T, GL_CLAMP_TO_EDGE);
  return t;
}

struct Program {
  GLuint id = 0;
  GLint R = -1, t = -1, k = -1, size = -1, nf = -1, distorted = -1, d = -1;
  void bind_camera_uniforms() {
    R = glGetUniformLocation(id, "u_R");
    t = glGetUniformLocation(id, "u_t");
    k = glGetUniformLocation(id, "u_k");
    size = glGetUniformLocation(id, "u_size");
    nf = glGetUniformLocation(id, "u_nf");
    distorted = glGetUniformLocation(id, "u_distorted");
    d = glGetUniformLocation(id, "u_d");
  }
};

// Binds the renderer's context to the calling thread for one call and releases it afterwards
// (also on exceptions), so a renderer may be created on one thread and used on another.
class CurrentScope {
 public:
  explicit CurrentScope(EglContext& egl) : egl_(egl) { egl_.make_current(); }
  ~CurrentScope() { egl_.release(); }
  CurrentScope(const CurrentScope&) = delete;
  CurrentScope& operator=(const CurrentScope&) = delete;

 private:
  EglContext& egl_;
};

}  // namespace

struct ToonRenderer::Impl {
  EglContext egl;
  int W, H;
  ToonParams params;
  bool toon_uploaded = false;

  Program toon, colour, depth;
  GLuint outline = 0, band_outline = 0, background = 0;
  GLuint vao = 0, vbo = 0, ibo = 0, screen_vao = 0, band_vao = 0, band_vbo = 0;
  GLuint fbo_toon = 0, tex_geom = 0;  // tex_out + tex_geom + rb_depth_out
  GLuint fbo_out = 0, tex_out = 0, rb_depth_out = 0;
  GLuint fbo_depth = 0, tex_depth = 0, rb_depth_depth = 0;
  GLuint tex_toon = 0, tex_background = 0;
  GLenum depth_read_format = GL_RGBA;

  Eigen::MatrixXi cached_F;
  GLsizei index_count = 0;
  std::vector<float> vertex_data;
  std::vector<unsigned> index_data;
  cv::Mat readback;

  // Outline candidates: edge adjacency of cached_F, the vertices on screen in the last upload
  // (valid when `screen_uv_ok`), and the band triangles drawn around the candidates.
  std::optional<OutlineEdges> outline_edges;
  GLenum cull_front_face = 0;  // GL_CW / GL_CCW: cull the other winding; 0: cull nothing
  Eigen::MatrixXd screen_uv;
  bool screen_uv_ok = false;
  std::vector<float> band_data;

  // Screen box of the figure in the last upload, in output pixels (for the outline scissor).
  int box_x0 = 0, box_y0 = 0, box_x1 = 0, box_y1 = 0;
  double near_z = 0.01, far_z = 100.0;

  Impl(int w, int h) : W(w), H(h) {
    glGenVertexArrays(1, &vao);
    glGenVertexArrays(1, &screen_vao);
    glGenBuffers(1, &vbo);
    glGenBuffers(1, &ibo);
    glBindVertexArray(vao);
    glBindBuffer(GL_ARRAY_BUFFER, vbo);
    glBindBuffer(GL_ELEMENT_ARRAY_BUFFER, ibo);
    for (GLuint a = 0; a < 3; ++a) {
      glEnableVertexAttribArray(a);
      glVertexAttribPointer(a, 3, GL_FLOAT, GL_FALSE, 9 * sizeof(float),
                            reinterpret_cast<const void*>(a * 3 * sizeof(float)));
    }
    glBindVertexArray(0);
    glGenVertexArrays(1, &band_vao);
    glGenBuffers(1, &band_vbo);
    glBindVertexArray(band_vao);
    glBindBuffer(GL_ARRAY_BUFFER, band_vbo);
    glEnableVertexAttribArray(0);
    glVertexAttribPointer(0, 2, GL_FLOAT, GL_FALSE, 2 * sizeof(float), nullptr);
    glBindVertexArray(0);

    toon.id = link(vertex_source(true), fragment_source(kToonFragment));
    colour.id = link(vertex_source(false), fragment_source(kColourFragment));
    depth.id = link(vertex_source(false), fragment_source(kDepthFragment));
    for (Program* p : {&toon, &colour, &depth}) p->bind_camera_uniforms();
    outline = link(kScreenVertex, fragment_source(kOutlineFragment));
    band_outline = link(kBandVertex, fragment_source(kOutlineFragment));
    background = link(kScreenVertex, fragment_source(kBackgroundFragment));

    // Output target (background, photo-real colour, outlines).
    tex_out = make_texture(GL_RGBA8, W, H, GL_RGBA, GL_UNSIGNED_BYTE);
    glGenRenderbuffers(1, &rb_depth_out);
    glBindRenderbuffer(GL_RENDERBUFFER, rb_depth_out);
    glRenderbufferStorage(GL_RENDERBUFFER, GL_DEPTH_COMPONENT24, W, H);
    glGenFramebuffers(1, &fbo_out);
    glBindFramebuffer(GL_FRAMEBUFFER, fbo_out);
    glFramebufferTexture2D(GL_FRAMEBUFFER, GL_COLOR_ATTACHMENT0, GL_TEXTURE_2D, tex_out, 0);
    glFramebufferRenderbuffer(GL_FRAMEBUFFER, GL_DEPTH_ATTACHMENT, GL_RENDERBUFFER, rb_depth_out);
    require_complete("output (RGBA8)");

    // Geometry pass of the toon render: the output plus the normal/depth target.
    tex_geom = make_texture(GL_RGBA16F, W, H, GL_RGBA, GL_HALF_FLOAT);
    glGenFramebuffers(1, &fbo_toon);
    glBindFramebuffer(GL_FRAMEBUFFER, fbo_toon);
    glFramebufferTexture2D(GL_FRAMEBUFFER, GL_COLOR_ATTACHMENT0, GL_TEXTURE_2D, tex_out, 0);
    glFramebufferTexture2D(GL_FRAMEBUFFER, GL_COLOR_ATTACHMENT1, GL_TEXTURE_2D, tex_geom, 0);
    glFramebufferRenderbuffer(GL_FRAMEBUFFER, GL_DEPTH_ATTACHMENT, GL_RENDERBUFFER, rb_depth_out);
    const GLenum bufs[2] = {GL_COLOR_ATTACHMENT0, GL_COLOR_ATTACHMENT1};
    glDrawBuffers(2, bufs);
    require_complete("toon geometry (RGBA8 + RGBA16F; needs EXT_color_buffer_float)");

    // Depth-map target.
    tex_depth = make_texture(GL_R32F, W, H, GL_RED, GL_FLOAT);
    glGenRenderbuffers(1, &rb_depth_depth);
    glBindRenderbuffer(GL_RENDERBUFFER, rb_depth_depth);
    glRenderbufferStorage(GL_RENDERBUFFER, GL_DEPTH_COMPONENT24, W, H);
    glGenFramebuffers(1, &fbo_depth);
    glBindFramebuffer(GL_FRAMEBUFFER, fbo_depth);
    glFramebufferTexture2D(GL_FRAMEBUFFER, GL_COLOR_ATTACHMENT0, GL_TEXTURE_2D, tex_depth, 0);
    glFramebufferRenderbuffer(GL_FRAMEBUFFER, GL_DEPTH_ATTACHMENT, GL_RENDERBUFFER, rb_depth_depth);
    require_complete("depth map (R32F; needs EXT_color_buffer_float)");
    GLint fmt = 0, type = 0;
    glGetIntegerv(GL_IMPLEMENTATION_COLOR_READ_FORMAT, &fmt);
    glGetIntegerv(GL_IMPLEMENTATION_COLOR_READ_TYPE, &type);
    depth_read_format = (fmt == GL_RED && type == GL_FLOAT) ? GL_RED : GL_RGBA;

    tex_toon = make_texture(GL_RGBA8, 1, 1, GL_RGBA, GL_UNSIGNED_BYTE);
    glGenTextures(1, &tex_background);
    glBindTexture(GL_TEXTURE_2D, tex_background);
    glTexParameteri(GL_TEXTURE_2D, GL_TEXTURE_MIN_FILTER, GL_LINEAR);
    glTexParameteri(GL_TEXTURE_2D, GL_TEXTURE_MAG_FILTER, GL_LINEAR);
    glTexParameteri(GL_TEXTURE_2D, GL_TEXTURE_WRAP_S, GL_CLAMP_TO_EDGE);
    glTexParameteri(GL_TEXTURE_2D, GL_TEXTURE_WRAP_T, GL_CLAMP_TO_EDGE);
    glBindFramebuffer(GL_FRAMEBUFFER, 0);
    glPixelStorei(GL_PACK_ALIGNMENT, 1);
    glPixelStorei(GL_UNPACK_ALIGNMENT, 1);
    check_gl("renderer set-up");
  }

  ~Impl() {
    // The context must be current to free GL objects; destroying the context frees them anyway,
    // so failing to bind here (wrong thread) only skips the explicit deletes.
    try {
      egl.make_current();
    } catch (const Error&) {
      return;
    }
    for (GLuint p : {toon.id, colour.id, depth.id, outline, band_outline, background})
      glDeleteProgram(p);
    const GLuint tex[] = {tex_geom, tex_out, tex_depth, tex_toon, tex_background};
    glDeleteTextures(5, tex);
    const GLuint rbs[] = {rb_depth_out, rb_depth_depth};
    glDeleteRenderbuffers(2, rbs);
    const GLuint fbos[] = {fbo_toon, fbo_out, fbo_depth};
    glDeleteFramebuffers(3, fbos);
    const GLuint bufs[] = {vbo, ibo, band_vbo};
    glDeleteBuffers(3, bufs);
    const GLuint vaos[] = {vao, screen_vao, band_vao};
    glDeleteVertexArrays(3, vaos);
  }

  void require_complete(const char* what) {
    const GLenum s = glCheckFramebufferStatus(GL_FRAMEBUFFER);
    if (s != GL_FRAMEBUFFER_COMPLETE)
      throw Error(std::string("render: framebuffer incomplete for ") + what + " (status 0x" +
                  std::to_string(s) + ", " + egl.renderer() + ")");
  }

  void upload_toon_map() {
    const auto& levels = params.toon_map.levels;
    std::vector<unsigned char> px;
    for (const auto& c : levels) px.insert(px.end(), {c[0], c[1], c[2], 255});
    glBindTexture(GL_TEXTURE_2D, tex_toon);
    glTexImage2D(GL_TEXTURE_2D, 0, GL_RGBA8, static_cast<GLsizei>(levels.size()), 1, 0, GL_RGBA,
                 GL_UNSIGNED_BYTE, px.data());
    toon_uploaded = true;
  }

  // Vertex buffer (position, normal, colour interleaved) and, when the topology changed, the
  // index buffer; also the near/far range and the figure's screen box for this camera.
  void upload_mesh(const surface::TriMesh& mesh, const appearance::Camera& cam) {
    const Eigen::Index n = mesh.V.rows();
    if (n > 0 && mesh.V.cols() != 3) throw Error("render: mesh V must be #V by 3");
    if (mesh.F.rows() > 0 && mesh.F.cols() != 3) throw Error("render: mesh F must be #F by 3");
    const bool has_n = mesh.N.rows() == n && mesh.N.cols() == 3 && n > 0;
    const bool has_c = mesh.C.rows() == n && mesh.C.cols() == 3 && n > 0;
    if (mesh.N.size() > 0 && !has_n) throw Error("render: mesh N must be empty or #V by 3");
    if (mesh.C.size() > 0 && !has_c) throw Error("render: mesh C must be empty or #V by 3");
    if (mesh.F.rows() != cached_F.rows() || mesh.F != cached_F) {
      if (mesh.F.size() > 0 && (mesh.F.minCoeff() < 0 || mesh.F.maxCoeff() >= n))
        throw Error("render: mesh F indexes a vertex outside 0.." + std::to_string(n - 1));
      index_data.resize(static_cast<std::size_t>(mesh.F.rows()) * 3);
      for (Eigen::Index f = 0; f < mesh.F.rows(); ++f)
        for (int k = 0; k < 3; ++k) index_data[f * 3 + k] = static_cast<unsigned>(mesh.F(f, k));
      glBindBuffer(GL_ELEMENT_ARRAY_BUFFER, ibo);
      glBufferData(GL_ELEMENT_ARRAY_BUFFER, static_cast<GLsizeiptr>(index_data.size() * 4),
                   index_data.data(), GL_STATIC_DRAW);
      index_count = static_cast<GLsizei>(index_data.size());
      cached_F = mesh.F;
      outline_edges.emplace(mesh.F);
      // A closed, consistently wound mesh hides its back faces from any camera outside it, so
      // they are culled (on llvmpipe each triangle costs set-up and rasterisation even when the
      // depth test rejects all of its pixels). Image rows run down, so faces counter-clockwise
      // seen from outside are clockwise in window coordinates.
      switch (surface::closure(mesh.V, mesh.F)) {
        case surface::Closure::kOutward: cull_front_face = GL_CW; break;
        case surface::Closure::kInward: cull_front_face = GL_CCW; break;
        case surface::Closure::kOpen: cull_front_face = 0; break;
      }
    } else if (mesh.F.size() > 0 && mesh.F.maxCoeff() >= n) {
      throw Error("render: mesh F indexes a vertex outside 0.." + std::to_string(n - 1));
    }
    Eigen::MatrixXd computed_normals;
    if (!has_n && n > 0) computed_normals = surface::vertex_normals(mesh.V, mesh.F);
    const Eigen::MatrixXd& N = has_n ? mesh.N : computed_normals;
    vertex_data.resize(static_cast<std::size_t>(n) * 9);
    double zmin = std::numeric_limits<double>::infinity(), zmax = -zmin;
    double umin = zmin, umax = -zmin, vmin = zmin, vmax = -zmin;
    screen_uv.resize(n, 2);
    const cv::Matx33d& R = cam.R;
    const double sx = static_cast<double>(W) / cam.width, sy = static_cast<double>(H) / cam.height;
    const double fx = cam.K(0, 0) * sx, fy = cam.K(1, 1) * sy;
    const double cx = (cam.K(0, 2) + 0.5) * sx - 0.5, cy = (cam.K(1, 2) + 0.5) * sy - 0.5;
    for (Eigen::Index i = 0; i < n; ++i) {
      float* p = &vertex_data[static_cast<std::size_t>(i) * 9];
      for (int k = 0; k < 3; ++k) {
        p[k] = static_cast<float>(mesh.V(i, k));
        p[3 + k] = static_cast<float>(N(i, k));
        p[6 + k] = has_c ? mesh.C(i, k) : 0.5f;
      }
      const double X = mesh.V(i, 0), Y = mesh.V(i, 1), Z = mesh.V(i, 2);
      const double z = R(2, 0) * X + R(2, 1) * Y + R(2, 2) * Z + cam.t[2];
      zmin = std::min(zmin, z);
      zmax = std::max(zmax, z);
      if (z > 1e-9) {
        const double u = fx * (R(0, 0) * X + R(0, 1) * Y + R(0, 2) * Z + cam.t[0]) / z + cx;
        const double v = fy * (R(1, 0) * X + R(1, 1) * Y + R(1, 2) * Z + cam.t[1]) / z + cy;
        umin = std::min(umin, u), umax = std::max(umax, u);
        vmin = std::min(vmin, v), vmax = std::max(vmax, v);
        screen_uv(i, 0) = u, screen_uv(i, 1) = v;
      }
    }
    glBindBuffer(GL_ARRAY_BUFFER, vbo);
    glBufferData(GL_ARRAY_BUFFER, static_cast<GLsizeiptr>(vertex_data.size() * sizeof(float)),
                 vertex_data.data(), GL_STREAM_DRAW);
    // Tight depth range for 24-bit precision; geometry nearer than 1 cm is clipped.
    near_z = std::max(1e-2, 0.9 * zmin);
    far_z = std::max(near_z * 1.01, 1.1 * zmax);
    if (!std::isfinite(far_z) || !std::isfinite(near_z)) near_z = 0.01, far_z = 100.0;
    // The outline bands need every vertex on screen as drawn: in front of the near plane (so no
    // triangle is clipped), and through a lens model the vertex shader has (no sensor tilt).
    const auto d14 = cam.distortion14();
    screen_uv_ok = n > 0 && zmin > near_z && std::isfinite(zmax) && d14[12] == 0 && d14[13] == 0;
    if (screen_uv_ok && cam.has_distortion()) {
      Eigen::MatrixXd uv;
      cam.project(mesh.V, uv);
      screen_uv.col(0) = (uv.col(0).array() + 0.5) * sx - 0.5;
      screen_uv.col(1) = (uv.col(1).array() + 0.5) * sy - 0.5;
    }
    // The screen box is exact for a pinhole camera; with lens distortion (or geometry behind the
    // camera) use the whole frame.
    if (cam.has_distortion() || zmin <= 1e-9 || !std::isfinite(umin)) {
      box_x0 = box_y0 = 0, box_x1 = W, box_y1 = H;
    } else {
      box_x0 = std::clamp(static_cast<int>(std::floor(umin)) - 20, 0, W);
      box_y0 = std::clamp(static_cast<int>(std::floor(vmin)) - 20, 0, H);
      box_x1 = std::clamp(static_cast<int>(std::ceil(umax)) + 21, 0, W);
      box_y1 = std::clamp(static_cast<int>(std::ceil(vmax)) + 21, 0, H);
    }
  }

  void set_camera(Program& p, const appearance::Camera& cam) {
    const double sx = static_cast<double>(W) / cam.width, sy = static_cast<double>(H) / cam.height;
    // Row-major cv::Matx -> column-major GLSL mat3: transpose on upload.
    float R[9];
    for (int i = 0; i < 3; ++i)
      for (int j = 0; j < 3; ++j) R[i * 3 + j] = static_cast<float>(cam.R(i, j));
    glUniformMatrix3fv(p.R, 1, GL_TRUE, R);
    glUniform3f(p.t, static_cast<float>(cam.t[0]), static_cast<float>(cam.t[1]),
                static_cast<float>(cam.t[2]));
    glUniform4f(p.k, static_cast<float>(cam.K(0, 0) * sx), static_cast<float>(cam.K(1, 1) * sy),
                static_cast<float>((cam.K(0, 2) + 0.5) * sx - 0.5),
                static_cast<float>((cam.K(1, 2) + 0.5) * sy - 0.5));
    glUniform2f(p.size, static_cast<float>(W), static_cast<float>(H));
    glUniform2f(p.nf, static_cast<float>(near_z), static_cast<float>(far_z));
    const auto d = cam.distortion14();
    float df[12];
    for (int i = 0; i < 12; ++i) df[i] = static_cast<float>(d[i]);
    glUniform1i(p.distorted, cam.has_distortion() ? 1 : 0);
    glUniform1fv(p.d, 12, df);
  }

  void draw_mesh() {
    if (index_count == 0) return;
    if (cull_front_face != 0) {
      glEnable(GL_CULL_FACE);
      glCullFace(GL_BACK);
      glFrontFace(cull_front_face);
    }
    glBindVertexArray(vao);
    glDrawElements(GL_TRIANGLES, index_count, GL_UNSIGNED_INT, nullptr);
    glBindVertexArray(0);
    glDisable(GL_CULL_FACE);
  }

  // Clears the output target to `rgb` (alpha 0) or draws the background frame over it.
  void draw_background(const cv::Mat& image, const cv::Vec3b& rgb) {
    glBindFramebuffer(GL_FRAMEBUFFER, fbo_out);
    glViewport(0, 0, W, H);
    glDisable(GL_DEPTH_TEST);
    glDisable(GL_SCISSOR_TEST);
    glClearColor(rgb[2] / 255.f, rgb[1] / 255.f, rgb[0] / 255.f, 0.f);  // BGRA bytes
    glClearDepthf(1.f);
    glClear(GL_COLOR_BUFFER_BIT | GL_DEPTH_BUFFER_BIT);
    if (image.empty()) return;
    cv::Mat bgr;
    if (image.type() == CV_8UC3) {
      bgr = image.isContinuous() ? image : image.clone();
    } else if (image.type() == CV_8UC1) {
      cv::cvtColor(image, bgr, cv::COLOR_GRAY2BGR);
    } else {
      throw Error("render: background must be CV_8UC3 (BGR) or CV_8UC1");
    }
    glBindTexture(GL_TEXTURE_2D, tex_background);
    // BGR bytes as GL "RGB": the shader passes them through, so the output bytes stay BGR.
    glTexImage2D(GL_TEXTURE_2D, 0, GL_RGB8, bgr.cols, bgr.rows, 0, GL_RGB, GL_UNSIGNED_BYTE,
                 bgr.data);
    glUseProgram(background);
    glActiveTexture(GL_TEXTURE0);
    glBindTexture(GL_TEXTURE_2D, tex_background);
    glUniform1i(glGetUniformLocation(background, "u_image"), 0);
    glBindVertexArray(screen_vao);
    glDrawArrays(GL_TRIANGLES, 0, 3);
    glBindVertexArray(0);
  }

  // Taps of the outline test for a line `width_px` wide (see kOutlineFragment), as x, y pairs.
  static std::vector<GLint> outline_taps(double width_px) {
    const double r = 0.5 * width_px;
    std::vector<GLint> taps;
    auto add = [&](double dx, double dy) {
      taps.push_back(static_cast<GLint>(std::lround(dx)));
      taps.push_back(static_cast<GLint>(std::lround(dy)));
    };
    if (r <= 0) return taps;
    const double a = std::max(1.0, r);
    add(a, 0), add(-a, 0), add(0, a), add(0, -a);
    if (r >= 2) {
      const double d = a * 0.7071;
      add(d, d), add(-d, d), add(d, -d), add(-d, -d);
    }
    if (r >= 3) {
      const double h = 0.5 * a, d = h * 0.7071;
      add(h, 0), add(-h, 0), add(0, h), add(0, -h), add(d, d), add(-d, d), add(d, -d), add(-d, -d);
    }
    return taps;
  }

  // Two triangles per band rectangle, in output pixel coordinates (a pixel's centre at its
  // index): the rectangle's edges lie on pixel boundaries.
  void build_bands(const std::vector<PixelRect>& rects) {
    band_data.clear();
    band_data.reserve(rects.size() * 12);
    for (const PixelRect& r : rects) {
      const float x0 = static_cast<float>(r.x0) - 0.5f, x1 = static_cast<float>(r.x1) - 0.5f;
      const float y0 = static_cast<float>(r.y0) - 0.5f, y1 = static_cast<float>(r.y1) - 0.5f;
      band_data.insert(band_data.end(), {x0, y0, x1, y0, x1, y1, x0, y0, x1, y1, x0, y1});
    }
  }

  void draw_outline(const surface::TriMesh& mesh, const ToonParams& p) {
    const std::vector<GLint> taps = outline_taps(p.outline_width_px);
    const auto tap_count = static_cast<GLsizei>(taps.size() / 2);
    const bool bands =
        p.outline_search == OutlineSearch::kMeshEdges && screen_uv_ok && outline_edges.has_value();
    const GLuint prog = bands ? band_outline : outline;
    glBindFramebuffer(GL_FRAMEBUFFER, fbo_out);
    glDisable(GL_DEPTH_TEST);
    glUseProgram(prog);
    glActiveTexture(GL_TEXTURE0);
    glBindTexture(GL_TEXTURE_2D, tex_geom);
    glUniform1i(glGetUniformLocation(prog, "u_geom"), 0);
    if (tap_count > 0) glUniform2iv(glGetUniformLocation(prog, "u_taps"), tap_count, taps.data());
    glUniform1i(glGetUniformLocation(prog, "u_tap_count"), tap_count);
    glUniform1f(glGetUniformLocation(prog, "u_cos_crease"),
                static_cast<float>(std::cos(p.crease_angle_deg * CV_PI / 180.0)));
    glUniform1f(glGetUniformLocation(prog, "u_depth_jump"), static_cast<float>(p.depth_jump));
    glUniform3f(glGetUniformLocation(prog, "u_outline"), p.outline_rgb[2] / 255.f,
                p.outline_rgb[1] / 255.f, p.outline_rgb[0] / 255.f);
    if (bands) {
      double longest = 0;
      for (GLsizei i = 0; i < tap_count; ++i)
        longest = std::max(longest, std::hypot(taps[2 * i], taps[2 * i + 1]));
      // A marked pixel has a tap across a candidate edge, so it lies within the longest tap of
      // it; half a pixel more for the float arithmetic of both rasterisations.
      build_bands(band_rectangles(outline_edges->candidates(mesh.V, screen_uv, p.crease_angle_deg),
                                  screen_uv, longest + 0.5, W, H));
      glUniform2f(glGetUniformLocation(prog, "u_size"), static_cast<float>(W),
                  static_cast<float>(H));
      glBindBuffer(GL_ARRAY_BUFFER, band_vbo);
      glBufferData(GL_ARRAY_BUFFER, static_cast<GLsizeiptr>(band_data.size() * sizeof(float)),
                   band_data.data(), GL_STREAM_DRAW);
      glBindVertexArray(band_vao);
      glDrawArrays(GL_TRIANGLES, 0, static_cast<GLsizei>(band_data.size() / 2));
    } else {
      glEnable(GL_SCISSOR_TEST);
      glScissor(box_x0, box_y0, box_x1 - box_x0, box_y1 - box_y0);
      glBindVertexArray(screen_vao);
      glDrawArrays(GL_TRIANGLES, 0, 3);
      glDisable(GL_SCISSOR_TEST);
    }
    glBindVertexArray(0);
  }

  cv::Mat read_output(cv::Mat* mask) {
    glBindFramebuffer(GL_FRAMEBUFFER, fbo_out);
    readback.create(H, W, CV_8UC4);
    glReadPixels(0, 0, W, H, GL_RGBA, GL_UNSIGNED_BYTE, readback.data);
    check_gl("read-back");
    cv::Mat out;
    cv::cvtColor(readback, out, cv::COLOR_BGRA2BGR);
    if (mask) {
      cv::extractChannel(readback, *mask, 3);
      cv::threshold(*mask, *mask, 0, 255, cv::THRESH_BINARY);
    }
    return out;
  }

  static void check_camera(const appearance::Camera& cam) {
    if (cam.width < 1 || cam.height < 1 || !(cam.K(0, 0) > 0) || !(cam.K(1, 1) > 0))
      throw Error("render: camera '" + cam.name + "' has no usable size or intrinsics");
  }

  cv::Vec3f light_world(const ToonParams& p, const appearance::Camera& cam) const {
    cv::Vec3d l = p.light_dir;
    if (p.light_space == LightSpace::kCamera) l = cam.R.t() * l;
    const double len = cv::norm(l);
    if (len > 0) l /= len;
    return cv::Vec3f(static_cast<float>(l[0]), static_cast<float>(l[1]), static_cast<float>(l[2]));
  }
};

namespace {
void validate(const ToonParams& p) {
  if (!(p.beta >= 0.0 && p.beta <= 1.0)) throw Error("render: beta must be in [0, 1]");
  if (!(p.outline_width_px >= 0.0 && p.outline_width_px <= 16.0))
    throw Error("render: outline width must be in [0, 16] pixels");
  if (!(p.crease_angle_deg > 0.0 && p.crease_angle_deg <= 180.0))
    throw Error("render: crease angle must be in (0, 180] degrees");
  if (!(p.depth_jump > 0.0)) throw Error("render: depth_jump must be > 0");
  if (p.toon_map.levels.empty() || p.toon_map.levels.size() > kMaxToonLevels)
    throw Error("render: the toon map needs 1.." + std::to_string(kMaxToonLevels) + " levels");
  if (!(cv::norm(p.light_dir) > 0)) throw Error("render: light direction must be non-zero");
}
}  // namespace

ToonRenderer::ToonRenderer(int width, int height) {
  if (width < 1 || height < 1 || width > 8192 || height > 8192)
    throw Error("render: output size " + std::to_string(width) + "x" + std::to_string(height) +
                " out of range (1..8192)");
  impl_ = std::make_unique<Impl>(width, height);
  impl_->upload_toon_map();
  impl_->egl.release();  // bound again by each call, on whichever thread makes it
  log::get("render")->info("toon renderer {}x{} on {} ({}, EGL {})", width, height,
                           impl_->egl.renderer(), impl_->egl.version(), impl_->egl.platform());
}

ToonRenderer::~ToonRenderer() = default;

int ToonRenderer::width() const {
  return impl_->W;
}
int ToonRenderer::height() const {
  return impl_->H;
}
std::string ToonRenderer::gl_renderer() const {
  return impl_->egl.renderer();
}
const ToonParams& ToonRenderer::params() const {
  return impl_->params;
}

void ToonRenderer::set_params(const ToonParams& params) {
  validate(params);
  const bool map_changed = !(params.toon_map.levels == impl_->params.toon_map.levels);
  impl_->params = params;
  if (map_changed) impl_->toon_uploaded = false;  // uploaded on the next render, on its thread
}

cv::Mat ToonRenderer::render_toon(const surface::TriMesh& mesh, const appearance::Camera& camera,
                                  const ToonParams& params, const cv::Mat& background,
                                  cv::Mat* mask) {
  set_params(params);
  return render_toon(mesh, camera, background, mask);
}

cv::Mat ToonRenderer::render_toon(const surface::TriMesh& mesh, const appearance::Camera& camera,
                                  const cv::Mat& background, cv::Mat* mask) {
  Impl& m = *impl_;
  Impl::check_camera(camera);
  const CurrentScope current(m.egl);
  if (!m.toon_uploaded) m.upload_toon_map();
  const ToonParams& p = m.params;
  m.upload_mesh(mesh, camera);

  // 1. Background into the output, then the figure over it: tau, and (facet normal, depth).
  m.draw_background(background, p.background_rgb);
  glBindFramebuffer(GL_FRAMEBUFFER, m.fbo_toon);
  const float zero[4] = {0, 0, 0, 0};
  glClearBufferfv(GL_COLOR, 1, zero);  // w = 0: no surface (the depth was cleared with the output)
  glEnable(GL_DEPTH_TEST);
  glDepthFunc(GL_LESS);
  glUseProgram(m.toon.id);
  m.set_camera(m.toon, camera);
  const cv::Vec3f l = m.light_world(p, camera);
  glUniform3f(glGetUniformLocation(m.toon.id, "u_light"), l[0], l[1], l[2]);
  glUniform1i(glGetUniformLocation(m.toon.id, "u_levels"),
              static_cast<GLint>(p.toon_map.levels.size()));
  glUniform1f(glGetUniformLocation(m.toon.id, "u_beta"), static_cast<float>(p.beta));
  glActiveTexture(GL_TEXTURE0);
  glBindTexture(GL_TEXTURE_2D, m.tex_toon);
  glUniform1i(glGetUniformLocation(m.toon.id, "u_toon"), 0);
  m.draw_mesh();

  // 2. Outlines over the output, where the normal/depth target shows a discontinuity.
  if (p.outline_width_px > 0 && m.index_count > 0) m.draw_outline(mesh, p);
  check_gl("render_toon");
  return m.read_output(mask);
}

cv::Mat ToonRenderer::render_colour(const surface::TriMesh& mesh, const appearance::Camera& camera,
                                    const ColourParams& params, const cv::Mat& background,
                                    cv::Mat* mask) {
  Impl& m = *impl_;
  Impl::check_camera(camera);
  if (!(params.shading >= 0 && params.shading <= 1) ||
      !(params.ambient >= 0 && params.ambient <= 1))
    throw Error("render: colour shading and ambient must be in [0, 1]");
  const CurrentScope current(m.egl);
  m.upload_mesh(mesh, camera);
  m.draw_background(background, params.background_rgb);
  glEnable(GL_DEPTH_TEST);
  glDepthFunc(GL_LESS);
  glUseProgram(m.colour.id);
  m.set_camera(m.colour, camera);
  cv::Vec3d l = params.light_dir;
  if (cv::norm(l) > 0) l /= cv::norm(l);
  glUniform3f(glGetUniformLocation(m.colour.id, "u_light"), static_cast<float>(l[0]),
              static_cast<float>(l[1]), static_cast<float>(l[2]));
  glUniform1f(glGetUniformLocation(m.colour.id, "u_shading"), static_cast<float>(params.shading));
  glUniform1f(glGetUniformLocation(m.colour.id, "u_ambient"), static_cast<float>(params.ambient));
  m.draw_mesh();
  check_gl("render_colour");
  return m.read_output(mask);
}

cv::Mat ToonRenderer::render_depth(const surface::TriMesh& mesh, const appearance::Camera& camera) {
  Impl& m = *impl_;
  Impl::check_camera(camera);
  const CurrentScope current(m.egl);
  m.upload_mesh(mesh, camera);
  glBindFramebuffer(GL_FRAMEBUFFER, m.fbo_depth);
  glViewport(0, 0, m.W, m.H);
  glDisable(GL_SCISSOR_TEST);
  const float empty[4] = {std::numeric_limits<float>::infinity(), 0, 0, 0};
  glClearBufferfv(GL_COLOR, 0, empty);
  glClearBufferfi(GL_DEPTH_STENCIL, 0, 1.0f, 0);
  glEnable(GL_DEPTH_TEST);
  glDepthFunc(GL_LESS);
  glUseProgram(m.depth.id);
  m.set_camera(m.depth, camera);
  m.draw_mesh();
  cv::Mat out(m.H, m.W, CV_32FC1);
  if (m.depth_read_format == GL_RED) {
    glReadPixels(0, 0, m.W, m.H, GL_RED, GL_FLOAT, out.data);
  } else {
    cv::Mat rgba(m.H, m.W, CV_32FC4);
    glReadPixels(0, 0, m.W, m.H, GL_RGBA, GL_FLOAT, rgba.data);
    cv::extractChannel(rgba, out, 0);
  }
  check_gl("render_depth");
  return out;
}

}  // namespace toonstage::render
