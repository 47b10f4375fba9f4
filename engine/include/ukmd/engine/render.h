// Render: a headless CPU ray caster on Embree 3 for pictures of part-segmented shapes and their
// motions. One primary ray per sample (a fixed regular n x n grid per pixel, no randomness), the
// first hit shaded Lambert (a key light fixed in the camera frame plus a headlight) + ambient,
// two-sided because PartNet meshes are not consistently oriented; misses take the background.
// Colours follow the paper's code: moving parts orange, static parts blue, rotation axes red,
// translation axes green (the kColor* constants).
// Frames: meshes, axes and the camera are in one world frame (the shape frame, +Y up). Images
// are 8-bit RGB, row-major, top row first: pixel (x, y) is at rgb[3 (y W + x)].
// Determinism: every pixel is computed independently from the inputs alone, rows are spread with
// parallel_for (one writer per row), and PNG encoding is deterministic, so the same input gives
// the same bytes for any thread count.
// Threading guarantees: the functions are reentrant; each builds and releases its own Embree
// scene on the given device.
#pragma once

#include <cstdint>
#include <filesystem>
#include <span>
#include <string>
#include <vector>

#include "ukmd/engine/mesh.h"
#include "ukmd/engine/types.h"

namespace ukmd {

class EmbreeDevice;

struct Color {
  float r = 0, g = 0, b = 0;  // linear [0, 1]
};

inline constexpr Color kColorMoving{1.00f, 0.55f, 0.10f};           // moving part: orange
inline constexpr Color kColorStatic{0.30f, 0.50f, 0.90f};           // static part: blue
inline constexpr Color kColorRotationAxis{0.90f, 0.05f, 0.05f};     // hinge axis: red
inline constexpr Color kColorTranslationAxis{0.05f, 0.75f, 0.10f};  // slider axis: green
inline constexpr Color kColorWhite{1.0f, 1.0f, 1.0f};

struct Image {
  int width = 0, height = 0;
  std::vector<uint8_t> rgb;  // 3 * width * height bytes, top row first

  Image() = default;
  Image(int w, int h, Color fill = kColorWhite);
  uint8_t* at(int x, int y) { return rgb.data() + 3 * (static_cast<size_t>(y) * width + x); }
  const uint8_t* at(int x, int y) const { return rgb.data() + 3 * (static_cast<size_t>(y) * width + x); }
};

// One mesh of a scene and its flat colour.
struct SceneMesh {
  Mesh mesh;  // world frame
  Color color;
};

// Pinhole camera looking from eye to target; `up` need not be orthogonal to the view.
struct Camera {
  Vec3f eye = Vec3f(0, 0, 3);
  Vec3f target = Vec3f::Zero();
  Vec3f up = Vec3f::UnitY();
  float fov_y_deg = 30.0f;  // vertical field of view

  // Pixel coordinates (x right, y down, pixel centres at +0.5) of world point p in a w x h
  // image; behind-the-camera points give NaN.
  Eigen::Vector2f project(const Vec3f& p, int w, int h) const;
};

// A camera looking at the centre of `bounds` from direction `view_dir` (target -> eye, world
// frame; default front-right-above for the +Y-up, +Z-front PartNet frame), as close as possible
// with every corner of `bounds` inside the w x h frame with `margin` (fraction of the half size).
Camera fit_camera(const Aabb& bounds, int w, int h, const Vec3f& view_dir = Vec3f(0.55f, 0.45f, 1.0f),
                  float fov_y_deg = 30.0f, float margin = 0.06f);
// As above, aimed at the centre of the meshes' bounds but as close as their vertices allow
// (tighter than the box corners, so thin or diagonal scenes fill the frame).
Camera fit_camera(std::span<const SceneMesh> meshes, int w, int h, const Vec3f& view_dir = Vec3f(0.55f, 0.45f, 1.0f),
                  float fov_y_deg = 30.0f, float margin = 0.06f);

struct RenderOptions {
  int width = 512, height = 512;
  int samples_per_side = 2;  // n x n regular sub-pixel samples (anti-aliasing); >= 1
  Color background = kColorWhite;
  float ambient = 0.30f;    // added to every lit surface
  float key = 0.55f;        // Lambert weight of the key light (upper left of the camera)
  float headlight = 0.30f;  // Lambert weight of the light at the eye
};

// Ray casts `meshes` (each its own Embree geometry; the geometry id picks the colour) seen by
// `camera`. Empty meshes are skipped; an empty scene gives the background. Throws
// std::invalid_argument for bad options or a mesh with out-of-range indices, std::runtime_error
// ("[embree] ...") when Embree fails. Parallel over rows.
Image render(const EmbreeDevice& device, std::span<const SceneMesh> meshes, const Camera& camera,
             const RenderOptions& options = {});
// As above with fit_camera over the vertices of all meshes.
Image render(const EmbreeDevice& device, std::span<const SceneMesh> meshes, const RenderOptions& options = {});

// A closed cylinder of `radius` from a to b with `segments` sides (>= 3): 2 segments side
// triangles plus a fan on each cap, 4 segments triangles in all.
Mesh cylinder_mesh(const Vec3f& a, const Vec3f& b, float radius, int segments = 16);
// A cylinder shaft from a to b with a cone head at b (head length 4 radius, width 2.5 radius).
Mesh arrow_mesh(const Vec3f& a, const Vec3f& b, float radius, int segments = 16);

// A rigid motion of a part: rotation by an angle (radians, right-handed about `axis`) through
// `pivot`, or translation by a distance along `axis`. `min`, `max` bound the parameter.
struct Articulation {
  enum class Kind : uint8_t { kRotation, kTranslation } kind = Kind::kRotation;
  Vec3f axis = Vec3f::UnitY();  // unit direction, world frame
  Vec3f pivot = Vec3f::Zero();  // a point on the axis (unused by translations except for drawing)
  float min = 0.0f, max = 0.0f;
};

// `mesh` moved by `articulation` at parameter `value` (angle or distance).
Mesh articulate(const Mesh& mesh, const Articulation& articulation, float value);

// The axis of `articulation` as an arrow, red for rotations, green for translations, 1.2 x the
// diagonal of `bounds` long (so it sticks out of them), radius 0.006 x the diagonal. A rotation
// axis is centred at its point nearest the centre of `bounds`; a translation (whose pivot carries
// no information) is drawn through the centre of `bounds`: pass the moving part's bounds.
SceneMesh axis_arrow(const Articulation& articulation, const Aabb& bounds);

// `frames` pictures side by side (each options.width x options.height) of `fixed` meshes plus
// `moving` meshes articulated at values evenly spaced over [min, max] (frame 0 at min; one frame
// at the midpoint when frames == 1), drawn with the axis arrow (a hinge's fitted to the whole rest
// scene, a slider's to the moving meshes). One camera fitted to all frames, so they compare.
Image render_strip(const EmbreeDevice& device, std::span<const SceneMesh> fixed, std::span<const SceneMesh> moving,
                   const Articulation& articulation, int frames, const RenderOptions& options = {});

// Images laid out left to right on one row (heights may differ: top-aligned, `background` below).
Image hstack(std::span<const Image> images, int gap = 0, Color background = kColorWhite);

// A grid of `columns` cells (each as large as the largest image, images top-left aligned) with
// `gap` pixels between cells and around the sheet; when `labels` is not empty (one per image) a
// label line is drawn under each image with the built-in 5x7 font scaled by `label_scale`
// (ASCII letters, digits and .,:;-_/()%+#=<>; lower case shown as upper case, others as '?').
Image contact_sheet(std::span<const Image> images, int columns, std::span<const std::string> labels = {}, int gap = 8,
                    int label_scale = 2, Color background = kColorWhite);

// Draws `text` with the built-in font, top-left corner at (x, y), clipped to the image.
void draw_text(Image& image, int x, int y, std::string_view text, int scale = 2, Color color = {});

// PNG bytes of `image` (stb_image_write, deterministic).
std::vector<uint8_t> encode_png(const Image& image);
// Writes encode_png(image) to `path` atomically (a temporary beside it, then a rename). Throws
// std::runtime_error naming the file when it cannot be written.
void write_png(const std::filesystem::path& path, const Image& image);

}  // namespace ukmd
