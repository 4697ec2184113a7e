#include "config/detail/yaml_reader.hpp"

#include <yaml-cpp/depthguard.h>

#include <fstream>
#include <sstream>

namespace pdr::config::detail {


Override parse_override(const std::string& text) {
  if (text.size() > kMaxOverrideBytes)
    throw ConfigError("--set " + text, text.substr(0, text.find('=')), "",
                      "longer than " + std::to_string(kMaxOverrideBytes) + " bytes",
                      "key.path=value of at most " + std::to_string(kMaxOverrideBytes) + " bytes");
  const std::size_t eq = text.find('=');
  if (eq == std::string::npos)
    throw ConfigError("--set " + text, text, "", "expected key.path=value", "e.g. --set controller.lambda=0.6");
  Override o{text, split_path(std::string_view(text).substr(0, eq))};
  for (const std::string& part : o.path)
    if (part.empty())
      throw ConfigError("--set " + text, text.substr(0, eq), "", "empty component in the key path",
                        "dot-separated keys, e.g. controller.q.a");
  return o;
}

void apply_override(YAML::Node& root, const Override& o) {
  const std::string key = o.text.substr(0, o.text.find('='));
  const std::string value_text = o.text.substr(o.text.find('=') + 1);
  const std::string where = "--set " + o.text;
  YAML::Node value;
  try {
    value = YAML::Load(value_text);
  } catch (const YAML::Exception& ex) {
    throw ConfigError(where, key, value_text, "not a YAML value (" + ex.msg + ")",
                      "a YAML scalar or flow node, e.g. 0.5, [-5, 5], {a: 0.25, b: 0.5}");
  }
  if (!root.IsMap()) root = YAML::Node(YAML::NodeType::Map);
  YAML::Node cur = root;
  std::string walked;
  for (std::size_t i = 0; i < o.path.size(); ++i) {
    const std::string& part = o.path[i];
    const bool last = i + 1 == o.path.size();
    walked = child_path(walked, part);
    if (cur.IsSequence()) {
      std::size_t index = 0;
      const auto [ptr, ec] = std::from_chars(part.data(), part.data() + part.size(), index);
      if (ec != std::errc() || ptr != part.data() + part.size() || index >= cur.size())
        throw ConfigError(where, walked, part, "not an index of this list",
                          "0.." + std::to_string(cur.size() == 0 ? 0 : cur.size() - 1));
      if (last) {
        cur[index] = value;
      } else {
        YAML::Node next = cur[index];
        cur.reset(next);
      }
    } else if (cur.IsMap()) {
      if (last) {
        cur[part] = value;
      } else {
        const YAML::Node& view = cur;
        if (!view[part].IsDefined() || view[part].IsNull()) cur[part] = YAML::Node(YAML::NodeType::Map);
        YAML::Node next = cur[part];
        cur.reset(next);
      }
    } else {
      throw ConfigError(where, walked.substr(0, walked.rfind('.') == std::string::npos ? 0 : walked.rfind('.')),
                        Loader::text_of(cur), "is a value, so '" + part + "' cannot be set inside it",
                        "a key path through maps and list indices");
    }
  }
}


Document parse_document(const std::string& yaml_text, const std::string& source_name,
                        const std::vector<std::string>& overrides, const std::vector<std::string>& time_base) {
  std::vector<Override> parsed;
  for (const std::string& o : overrides) parsed.push_back(parse_override(o));
  if (yaml_text.size() > kMaxConfigBytes)
    throw ConfigError(source_name, "(file)", "", "larger than " + std::to_string(kMaxConfigBytes) + " bytes",
                      "a YAML config of at most 1 MiB (pdr's are a few KiB)");
  YAML::Node root;
  try {
    root = YAML::Load(yaml_text);
  } catch (const YAML::DeepRecursion& ex) {
    // yaml-cpp's parser refuses deep nesting itself (before its recursion can overflow the stack),
    // with the message "bad file".
    throw ConfigError(source_name + ":" + std::to_string(ex.mark.line + 1), "(yaml)", "",
                      "nested deeper than " + std::to_string(ex.depth()) + " levels",
                      "YAML 1.2 nested a few levels deep");
  } catch (const YAML::Exception& ex) {
    const std::string where =
        ex.mark.is_null() ? source_name : source_name + ":" + std::to_string(ex.mark.line + 1);
    throw ConfigError(where, "(yaml)", "", "syntax error: " + ex.msg, "YAML 1.2");
  }
  for (const Override& o : parsed) apply_override(root, o);
  return Document{root, Loader(source_name, parsed, time_base)};
}

std::string read_file(const std::string& path, const std::string& what) {
  std::ifstream in(path, std::ios::binary);
  if (!in) throw ConfigError(path, "(file)", "", "cannot open the " + what, "a readable YAML file");
  // At most one byte more than parse_document() accepts: a huge file (or /dev/zero) is not read whole.
  std::string text(kMaxConfigBytes + 1, '\0');
  in.read(text.data(), static_cast<std::streamsize>(text.size()));
  if (in.bad()) throw ConfigError(path, "(file)", "", "cannot read the " + what, "a readable YAML file");
  text.resize(static_cast<std::size_t>(in.gcount()));
  return text;
}

}  // namespace pdr::config::detail
