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

}  // namespace rod::test
