#pragma once
/// Scenes written object by object in tests, without the Radiance parser, so that the
/// renderer's tests do not depend on it.
#include <string>
#include <vector>

#include "rod/scene/scene_description.h"

namespace rod::test {

class SceneWriter {
 public:
  /// Adds `modifier type name` with real arguments; returns the object's index.
  int add(int modifier, std::string type, std::string name, std::vector<double> reals,
          std::vector<std::string> strings = {}) {
    RadObject o;
    o.modifier = modifier;
    o.modifier_name = modifier < 0 ? "void" : description.objects[std::size_t(modifier)].name;
    o.type = std::move(type);
    o.name = std::move(name);
    o.reals = std::move(reals);
    o.strings = std::move(strings);
    o.where = {"test.rad", int(description.objects.size()) + 1, ""};
    description.objects.push_back(std::move(o));
    return int(description.objects.size()) - 1;
  }
  SceneDescription description;
};

/// The renderer tests' small room: a white floor and back wall, a glossy red sphere
/// named "ball" whose material is named `sphere_material`, and a ceiling lamp panel.
inline void add_small_room(SceneWriter& w, const std::string& sphere_material = "red") {
  const int white = w.add(-1, "plastic", "white", {0.7, 0.7, 0.7, 0, 0});
  const int red = w.add(-1, "plastic", sphere_material, {0.7, 0.1, 0.1, 0.05, 0.1});
  const int lamp = w.add(-1, "light", "lamp", {10, 10, 10});
  w.add(white, "polygon", "floor", {0, 0, 0, 2, 0, 0, 2, 2, 0, 0, 2, 0});
  w.add(white, "polygon", "back", {0, 2, 0, 2, 2, 0, 2, 2, 2, 0, 2, 2});
  w.add(red, "sphere", "ball", {1, 1.2, 0.3, 0.3});
  w.add(lamp, "polygon", "panel", {0.8, 0.8, 1.9, 0.8, 1.2, 1.9, 1.2, 1.2, 1.9, 1.2, 0.8, 1.9});
}

}  // namespace rod::test
