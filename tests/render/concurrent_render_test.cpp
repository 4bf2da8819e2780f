// Several renderers at once on several threads, as the simulated stage runs them (one per
// simulated camera plus the daemon's toon view). All contexts share one EGL display, i.e. one
// llvmpipe screen, whose resource maps walk every context's binned scenes (egl_context.hpp), so
// GL work is serialised by EglContext's GL lock. The first test is a stress check of results
// under concurrency: the unlocked race it would hit is rare (the daemon crashed about once per
// several minutes of rendering), so it is no reliable reproducer; the second checks the lock
// itself, deterministically.
#include <gtest/gtest.h>

#include <atomic>
#include <chrono>
#include <string>
#include <thread>
#include <vector>

#include "core/render/egl_context.hpp"
#include "core/render/toon_renderer.hpp"
#include "tests/render/test_meshes.hpp"

namespace tr = toonstage::render;
namespace ta = toonstage::appearance;
using toonstage::test::uv_sphere;

namespace {

constexpr int kW = 96, kH = 72;

ta::Camera camera(int i) {
  std::string name = "c";  // not "c" + to_string(i): GCC 12 -O3 warns falsely (-Wrestrict)
  name += std::to_string(i);
  return ta::Camera::look_at(name, kW, kH, 40.0, {0.3 + 0.5 * i, 1.2, 3.0 - 0.3 * i}, {0, 1, 0});
}

}  // namespace

TEST(ConcurrentRender, ManyRenderersOnManyThreadsKeepTheirOwnResults) {
  constexpr int kThreads = 4;
  const auto mesh = uv_sphere(0.5, {0, 1, 0}, 12, 24);
  const cv::Mat background(kH, kW, CV_8UC3, cv::Scalar(30, 120, 200));
  // Per thread: the expected frames, rendered before any concurrency.
  std::vector<cv::Mat> ref_colour(kThreads), ref_toon(kThreads), ref_depth(kThreads);
  {
    tr::ToonRenderer r(kW, kH);
    for (int i = 0; i < kThreads; ++i) {
      ref_colour[i] = r.render_colour(mesh, camera(i));
      ref_toon[i] = r.render_toon(mesh, camera(i), background);
      ref_depth[i] = r.render_depth(mesh, camera(i));
    }
  }
  std::atomic<bool> go{false};
  std::atomic<int> ready{0}, mismatches{0}, frames{0};
  // Set once every renderer exists: creating one takes seconds under TSan, which used up a
  // window counted from before (no frame rendered, the test failed).
  std::chrono::steady_clock::time_point until;
  std::vector<std::thread> threads;
  for (int i = 0; i < kThreads; ++i) {
    threads.emplace_back([&, i] {
      // Created and destroyed on this thread while the others render (context set-up and
      // teardown are serialised with their GL work too).
      tr::ToonRenderer r(kW, kH);
      ++ready;
      while (!go.load()) std::this_thread::yield();
      // At least one round per thread, however slow (one round took the whole window under
      // TSan): every renderer draws while the others are alive and drawing.
      do {
        // VBO upload + read-back; texture upload + two passes + read-back; float read-back.
        if (cv::norm(r.render_colour(mesh, camera(i)), ref_colour[i], cv::NORM_INF) != 0)
          ++mismatches;
        if (cv::norm(r.render_toon(mesh, camera(i), background), ref_toon[i], cv::NORM_INF) != 0)
          ++mismatches;
        if (cv::countNonZero(r.render_depth(mesh, camera(i)) != ref_depth[i]) != 0) ++mismatches;
        frames += 3;
      } while (std::chrono::steady_clock::now() < until);
    });
  }
  while (ready.load() < kThreads) std::this_thread::yield();
  until = std::chrono::steady_clock::now() + std::chrono::milliseconds(1500);
  go = true;  // publishes `until` to the threads
  for (auto& t : threads) t.join();
  EXPECT_EQ(mismatches.load(), 0);
  EXPECT_GE(frames.load(), kThreads * 3);
}

// The GL lock itself (deterministic, unlike the race above): while one thread has a context
// current, another thread can neither create nor bind one; it proceeds once the first releases.
TEST(ConcurrentRender, ACurrentContextHoldsOffTheOtherThreads) {
  tr::EglContext a;  // current here: this thread holds the GL lock
  std::atomic<bool> bound{false};
  std::thread other([&] {
    tr::EglContext b;  // creating (and binding) it waits for the lock
    bound = true;
    b.release();
  });
  std::this_thread::sleep_for(std::chrono::milliseconds(200));
  EXPECT_FALSE(bound.load()) << "a second context was bound while the first was current";
  a.release();
  other.join();
  EXPECT_TRUE(bound.load());
  a.make_current();  // free again: binding does not wait
  a.release();
}

// The lock is per thread and re-entrant in the ways the renderer and EglContext's own
// contract use it: two contexts alive on one thread, made current in turn, and a context
// created on one thread and bound on another after its release.
TEST(ConcurrentRender, TwoContextsOnOneThreadAndHandOver) {
  tr::EglContext a;  // current here, lock held
  tr::EglContext b;  // switches this thread to b: the lock stays held, not taken twice
  a.make_current();
  b.make_current();
  b.release();  // nothing current here: the lock is free
  std::thread([&] {
    a.make_current();  // would wait forever if this thread's release had not freed it
    a.release();
  }).join();
  a.make_current();
  a.release();
}
