#include "speculum/scene/xml_parser.h"

#include "speculum/core/frame.h"
#include "speculum/core/log.h"

#include <pugixml.hpp>

#include <algorithm>
#include <charconv>
#include <cmath>
#include <fstream>
#include <initializer_list>
#include <iterator>
#include <sstream>
#include <stdexcept>
#include <system_error>
#include <unordered_map>

namespace fs = std::filesystem;

namespace speculum {

// ---------------------------------------------------------------------------------------------
// SceneNode helpers
// ---------------------------------------------------------------------------------------------

std::vector<const SceneChild *> SceneNode::children_of(ObjectKind k) const {
    std::vector<const SceneChild *> out;
    for (const SceneChild &c : children)
        if (c.node && c.node->kind == k) out.push_back(&c);
    return out;
}

const SceneChild *SceneNode::child(const std::string &name) const {
    for (const SceneChild &c : children)
        if (c.name == name) return &c;
    return nullptr;
}

std::string SceneNode::describe() const {
    std::string s = fmt::format("<{}", object_kind_name(kind));
    if (!type.empty()) s += fmt::format(" type=\"{}\"", type);
    if (!id.empty()) s += fmt::format(" id=\"{}\"", id);
    return s + ">";
}

std::optional<ObjectKind> object_kind_from_tag(std::string_view tag) {
    static const std::pair<std::string_view, ObjectKind> kinds[] = {
        {"shape", ObjectKind::Shape},           {"bsdf", ObjectKind::BSDF},
        {"texture", ObjectKind::Texture},       {"emitter", ObjectKind::Emitter},
        {"sensor", ObjectKind::Sensor},         {"film", ObjectKind::Film},
        {"rfilter", ObjectKind::RFilter},       {"sampler", ObjectKind::Sampler},
        {"integrator", ObjectKind::Integrator}, {"medium", ObjectKind::Medium},
        {"phase", ObjectKind::Phase},           {"subsurface", ObjectKind::Subsurface},
        {"volume", ObjectKind::Volume},
    };
    for (const auto &[name, kind] : kinds)
        if (name == tag) return kind;
    return std::nullopt;
}

// ---------------------------------------------------------------------------------------------
// Black body colour
// ---------------------------------------------------------------------------------------------

namespace {

/// One lobe of the piecewise Gaussian CIE fit: different widths left and right of the mean.
double cie_lobe(double x, double mu, double sigma_left, double sigma_right) {
    const double t = (x - mu) / (x < mu ? sigma_left : sigma_right);
    return std::exp(-0.5 * t * t);
}

/// CIE 1931 2-degree colour matching functions, multi-lobe analytic fit of Wyman, Sloan and
/// Shirley, "Simple Analytic Approximations to the CIE XYZ Color Matching Functions" (JCGT 2013).
Vec3 cie_xyz_bar(double nm) {
    const double x = 1.056 * cie_lobe(nm, 599.8, 37.9, 31.0) +
                     0.362 * cie_lobe(nm, 442.0, 16.0, 26.7) -
                     0.065 * cie_lobe(nm, 501.1, 20.4, 26.2);
    const double y = 0.821 * cie_lobe(nm, 568.8, 46.9, 40.5) +
                     0.286 * cie_lobe(nm, 530.9, 16.3, 31.1);
    const double z = 1.217 * cie_lobe(nm, 437.0, 11.8, 36.0) +
                     0.681 * cie_lobe(nm, 459.0, 26.0, 13.8);
    return {x, y, z};
}

/// Planck's law: spectral radiance in W / (m^2 sr nm) at wavelength `nm`.
double planck(double nm, double temperature) {
    constexpr double c = 299792458.0, h = 6.62607015e-34, k = 1.380649e-23;
    const double lambda = nm * 1e-9;
    const double denom = std::expm1(h * c / (lambda * k * temperature));
    if (!(denom < Infinity)) return 0;
    return 2 * h * c * c / (std::pow(lambda, 5) * denom) * 1e-9;
}

} // namespace

Spectrum blackbody_to_rgb(double temperature) {
    constexpr double lo = 360, hi = 830;
    constexpr int steps = 470; // 1 nm
    Vec3 xyz(0, 0, 0);
    double y_norm = 0;
    for (int i = 0; i <= steps; ++i) {
        const double nm = lo + (hi - lo) * i / steps;
        const double w = (i == 0 || i == steps) ? 0.5 : 1.0;
        const Vec3 bar = cie_xyz_bar(nm);
        xyz += bar * (w * planck(nm, temperature));
        y_norm += w * bar.y;
    }
    xyz = xyz / y_norm;
    // XYZ -> linear sRGB (Rec. 709 primaries, D65 white).
    return {3.240479 * xyz.x - 1.537150 * xyz.y - 0.498535 * xyz.z,
            -0.969256 * xyz.x + 1.875991 * xyz.y + 0.041556 * xyz.z,
            0.055648 * xyz.x - 0.204043 * xyz.y + 1.057311 * xyz.z};
}

// ---------------------------------------------------------------------------------------------
// Parser
// ---------------------------------------------------------------------------------------------

namespace {

bool is_space(char c) { return c == ' ' || c == '\t' || c == '\n' || c == '\r'; }
bool is_ident(char c) {
    return (c >= 'a' && c <= 'z') || (c >= 'A' && c <= 'Z') || (c >= '0' && c <= '9') || c == '_';
}

std::string_view trim(std::string_view s) {
    while (!s.empty() && is_space(s.front())) s.remove_prefix(1);
    while (!s.empty() && is_space(s.back())) s.remove_suffix(1);
    return s;
}

bool iequals(std::string_view a, std::string_view b) {
    return a.size() == b.size() && std::equal(a.begin(), a.end(), b.begin(), [](char x, char y) {
               return std::tolower(static_cast<unsigned char>(x)) ==
                      std::tolower(static_cast<unsigned char>(y));
           });
}

/// Splits at any run of the separator characters (empty tokens are dropped).
std::vector<std::string_view> tokenize(std::string_view s, std::string_view seps = ", \t\r\n") {
    std::vector<std::string_view> out;
    size_t i = 0;
    while (i < s.size()) {
        while (i < s.size() && seps.find(s[i]) != std::string_view::npos) ++i;
        const size_t start = i;
        while (i < s.size() && seps.find(s[i]) == std::string_view::npos) ++i;
        if (i > start) out.push_back(s.substr(start, i - start));
    }
    return out;
}

/// Strict decimal floating-point number (the whole token, finite).
std::optional<double> to_double(std::string_view s) {
    s = trim(s);
    if (!s.empty() && s.front() == '+') s.remove_prefix(1);
    if (s.empty() || s.front() == '+') return std::nullopt;
    double v = 0;
    const auto [ptr, ec] = std::from_chars(s.data(), s.data() + s.size(), v);
    if (ec != std::errc() || ptr != s.data() + s.size() || !std::isfinite(v)) return std::nullopt;
    return v;
}

enum class IntResult { Ok, Invalid, Overflow };

IntResult to_int64(std::string_view s, int64_t &out) {
    s = trim(s);
    if (!s.empty() && s.front() == '+') s.remove_prefix(1);
    if (s.empty() || s.front() == '+') return IntResult::Invalid;
    const auto [ptr, ec] = std::from_chars(s.data(), s.data() + s.size(), out);
    if (ec == std::errc::result_out_of_range) return IntResult::Overflow;
    if (ec != std::errc() || ptr != s.data() + s.size()) return IntResult::Invalid;
    return IntResult::Ok;
}

std::string join(const std::vector<std::string> &v, std::string_view sep) {
    std::string out;
    for (size_t i = 0; i < v.size(); ++i) {
        if (i) out += sep;
        out += v[i];
    }
    return out;
}

template <typename List> bool contains(const List &list, std::string_view s) {
    return std::find(std::begin(list), std::end(list), s) != std::end(list);
}
bool contains(std::initializer_list<std::string_view> list, std::string_view s) {
    return std::find(list.begin(), list.end(), s) != list.end();
}

constexpr std::string_view property_tags[] = {"integer", "float",    "boolean",   "string",
                                              "point",   "vector",   "rgb",       "srgb",
                                              "spectrum", "blackbody", "transform"};
constexpr std::string_view transform_ops[] = {"translate", "rotate", "scale",
                                              "matrix",    "lookat", "lookAt"};

const char *valid_tags_text() {
    return "scene (root only), shape, bsdf, texture, emitter, sensor, film, rfilter, sampler, "
           "integrator, medium, phase, subsurface, volume, ref, alias, default, include, integer, float, "
           "boolean, string, point, vector, rgb, srgb, spectrum, blackbody, transform (containing "
           "translate, rotate, scale, matrix, lookat)";
}

/// One loaded XML file with a line index for turning byte offsets into line:column.
struct SourceFile {
    std::string name;     ///< as shown in locations
    fs::path directory;   ///< absolute folder of the file
    std::string text;
    std::vector<size_t> line_starts;

    void index_lines() {
        line_starts.clear();
        line_starts.push_back(0);
        for (size_t i = 0; i < text.size(); ++i)
            if (text[i] == '\n') line_starts.push_back(i + 1);
    }

    SourceLocation location_at(ptrdiff_t offset) const {
        if (offset < 0) return {name, 0, 0};
        const size_t off = std::min(size_t(offset), text.size());
        const auto it = std::upper_bound(line_starts.begin(), line_starts.end(), off);
        const size_t line = size_t(it - line_starts.begin()); // >= 1
        return {name, int(line), int(off - line_starts[line - 1] + 1)};
    }

    /// Offset of attribute `attr` inside the start tag whose name begins at `name_offset`.
    ptrdiff_t attribute_offset(ptrdiff_t name_offset, std::string_view attr) const {
        const std::string &t = text;
        size_t i = size_t(name_offset);
        while (i < t.size() && !is_space(t[i]) && t[i] != '>' && t[i] != '/') ++i;
        while (i < t.size()) {
            while (i < t.size() && is_space(t[i])) ++i;
            if (i >= t.size() || t[i] == '>' || t[i] == '/') break;
            const size_t start = i;
            while (i < t.size() && !is_space(t[i]) && t[i] != '=' && t[i] != '>' && t[i] != '/')
                ++i;
            const std::string_view name(t.data() + start, i - start);
            while (i < t.size() && is_space(t[i])) ++i;
            if (i < t.size() && t[i] == '=') {
                ++i;
                while (i < t.size() && is_space(t[i])) ++i;
                if (i < t.size() && (t[i] == '"' || t[i] == '\'')) {
                    const char q = t[i++];
                    while (i < t.size() && t[i] != q) ++i;
                    if (i < t.size()) ++i;
                }
            }
            if (name == attr) return ptrdiff_t(start);
            if (i == start) ++i; // never stall on unexpected characters
        }
        return -1;
    }
};

SourceLocation node_location(const SourceFile &f, const pugi::xml_node &n) {
    ptrdiff_t off = n.offset_debug();
    if (off > 0 && n.type() == pugi::node_element && f.text[size_t(off) - 1] == '<') --off;
    return f.location_at(off);
}

std::unique_ptr<SourceFile> read_source(const fs::path &path, const std::string &display,
                                        const SourceLocation &requested_at) {
    std::ifstream in(path, std::ios::binary);
    if (!in) throw_scene_error(requested_at, "cannot open file '{}'", path.string());
    auto f = std::make_unique<SourceFile>();
    f->name = display;
    std::error_code ec;
    fs::path abs = fs::absolute(path, ec);
    f->directory = (ec ? path : abs).lexically_normal().parent_path();
    std::ostringstream ss;
    ss << in.rdbuf();
    f->text = std::move(ss).str();
    f->index_lines();
    return f;
}

fs::path canonical_key(const fs::path &p) {
    std::error_code ec;
    fs::path c = fs::weakly_canonical(fs::absolute(p, ec), ec);
    return ec ? fs::absolute(p).lexically_normal() : c;
}

/// An XML element with its attributes already `$`-substituted and checked against the
/// attributes its tag allows.
struct Element {
    pugi::xml_node xml;
    const SourceFile *file = nullptr;
    std::string tag;
    SourceLocation location;
    std::vector<std::pair<std::string, std::string>> attrs;

    const std::string *get(std::string_view name) const {
        for (const auto &[n, v] : attrs)
            if (n == name) return &v;
        return nullptr;
    }
    std::string get_or(std::string_view name, const std::string &def = {}) const {
        const std::string *v = get(name);
        return v ? *v : def;
    }
    SourceLocation attr_location(std::string_view name) const {
        const ptrdiff_t off = xml.offset_debug();
        if (off < 0) return location;
        const ptrdiff_t a = file->attribute_offset(off, name);
        return a < 0 ? location : file->location_at(a);
    }
    /// The attribute's value; error if it is missing (or empty, unless `allow_empty`).
    const std::string &require(std::string_view name, bool allow_empty = false) const {
        const std::string *v = get(name);
        if (!v) throw_scene_error(location, "<{}>: missing required attribute '{}'", tag, name);
        if (!allow_empty && trim(*v).empty())
            throw_scene_error(attr_location(name), "<{}>: attribute '{}' is empty", tag, name);
        return *v;
    }
    /// Prefix for messages: `<float name="fov">`.
    std::string what() const {
        const std::string *n = get("name");
        return n ? fmt::format("<{} name=\"{}\">", tag, *n) : fmt::format("<{}>", tag);
    }
};

using Params = std::map<std::string, std::string, std::less<>>;

class Parser {
public:
    explicit Parser(const ParseOptions &opts) : m_opts(opts) {}

    /// Deepest accepted nesting of object tags (a bsdf in a bsdf in a shape is 3).
    static constexpr int k_max_object_depth = 256;

    std::shared_ptr<SceneNode> run(std::unique_ptr<SourceFile> file, const fs::path &key) {
        Params params(m_opts.defines.begin(), m_opts.defines.end());
        m_include_stack.push_back({key, file->name});
        std::shared_ptr<SceneNode> root = parse_document(*file, params, nullptr);
        m_include_stack.pop_back();
        try {
            resolve_ids();
            check_cycles(*root);
        } catch (const SceneError &) {
            // A reference cycle is also a shared_ptr cycle: break it, or its nodes would leak.
            for (const PendingRef &r : m_refs) r.parent->children[r.index].node.reset();
            throw;
        }
        return root;
    }

private:
    struct IdEntry {
        std::shared_ptr<SceneNode> node; ///< null for an alias until resolved
        std::string alias_of;
        SourceLocation location;
    };
    struct PendingRef {
        SceneNode *parent;
        size_t index;
        std::string id;
        SourceLocation location;
    };
    struct Context {
        const SourceFile *file;
        Params params;
    };

    const ParseOptions &m_opts;
    int m_object_depth = 0;
    std::unordered_map<std::string, IdEntry> m_ids;
    std::vector<std::string> m_alias_order;
    std::vector<PendingRef> m_refs;
    std::vector<std::pair<fs::path, std::string>> m_include_stack;
    /// Names of properties and named children per node, for duplicate detection.
    std::unordered_map<const SceneNode *, std::unordered_map<std::string, SourceLocation>> m_names;
    bool m_warned_blackbody = false;

    // --- Documents ------------------------------------------------------------------------

    std::shared_ptr<SceneNode> parse_document(const SourceFile &file, const Params &params,
                                              SceneNode *target) {
        pugi::xml_document doc;
        const pugi::xml_parse_result res =
            doc.load_buffer(file.text.data(), file.text.size(), pugi::parse_default,
                            pugi::encoding_auto);
        if (!res)
            throw_scene_error(file.location_at(res.offset), "XML parse error: {}",
                              res.description());
        pugi::xml_node root;
        for (pugi::xml_node n : doc.children()) {
            if (n.type() != pugi::node_element) continue;
            if (root)
                throw_scene_error(node_location(file, n),
                                  "only one root element is allowed (found a second one, <{}>)",
                                  n.name());
            root = n;
        }
        if (!root) throw_scene_error(file.location_at(0), "the file contains no XML element");

        Context ctx{&file, params};
        if (std::string_view(root.name()) != "scene")
            throw_scene_error(node_location(file, root),
                              "the root element must be <scene version=\"0.6.0\">, found <{}>",
                              root.name());
        const Element e = element(root, ctx, {"version"});
        check_version(e);

        std::shared_ptr<SceneNode> node;
        if (!target) {
            node = std::make_shared<SceneNode>();
            node->kind = ObjectKind::Scene;
            node->location = e.location;
            node->directory = file.directory;
            node->props = Properties("scene", e.location);
            target = node.get();
        }
        parse_children(root, *target, ctx);
        return node;
    }

    static void check_version(const Element &e) {
        const std::string *v = e.get("version");
        if (!v)
            throw_scene_error(e.location,
                              "<scene>: missing 'version' attribute (this renderer reads "
                              "Mitsuba 0.5/0.6 scenes, e.g. <scene version=\"0.6.0\">)");
        const auto parts = tokenize(*v, ".");
        std::vector<int64_t> nums;
        bool ok = (parts.size() == 2 || parts.size() == 3) &&
                  std::count(v->begin(), v->end(), '.') == ptrdiff_t(parts.size() - 1);
        for (auto p : parts) {
            int64_t n = 0;
            if (p.empty() || p.front() == '-' || p.front() == '+' ||
                to_int64(p, n) != IntResult::Ok || trim(p).size() != p.size())
                ok = false;
            nums.push_back(n);
        }
        const SourceLocation loc = e.attr_location("version");
        if (!ok)
            throw_scene_error(loc, "<scene>: invalid version '{}' (expected e.g. \"0.6.0\")", *v);
        if (nums[0] >= 2)
            throw_scene_error(loc,
                              "unsupported scene version '{}': Mitsuba 2/3 scenes use a different "
                              "format (this renderer reads Mitsuba 0.5/0.6 scenes)",
                              *v);
        if (nums[0] != 0 || (nums[1] != 5 && nums[1] != 6))
            throw_scene_error(loc,
                              "unsupported scene version '{}': this renderer reads Mitsuba "
                              "0.5/0.6 scenes (upgrade older ones with Mitsuba 0.6)",
                              *v);
    }

    // --- Elements and attributes ----------------------------------------------------------

    Element element(const pugi::xml_node &xml, const Context &ctx,
                    std::initializer_list<std::string_view> allowed) {
        Element e;
        e.xml = xml;
        e.file = ctx.file;
        e.tag = xml.name();
        e.location = node_location(*ctx.file, xml);
        for (const pugi::xml_attribute &a : xml.attributes()) {
            const std::string_view name = a.name();
            // Namespace declarations and schema hints (xmlns, xsi:...) are ignored.
            if (name.substr(0, 5) == "xmlns" || name.find(':') != std::string_view::npos)
                continue;
            if (!contains(allowed, name)) {
                std::vector<std::string> names(allowed.begin(), allowed.end());
                throw_scene_error(e.attr_location(name),
                                  "<{}>: unexpected attribute '{}' (allowed: {})", e.tag, name,
                                  names.empty() ? std::string("none") : join(names, ", "));
            }
            if (e.get(name))
                throw_scene_error(e.attr_location(name), "<{}>: duplicate attribute '{}'", e.tag,
                                  name);
            e.attrs.emplace_back(std::string(name), substitute(e, name, a.value(), ctx.params));
        }
        return e;
    }

    /// Replaces `$name` by the value of parameter `name`. When the longest identifier after
    /// the `$` is not a parameter, its longest prefix that is one is used (as Mitsuba's plain
    /// string replacement would); a `$` not followed by an identifier character is kept.
    static std::string substitute(const Element &e, std::string_view attr, std::string_view value,
                                  const Params &params) {
        if (value.find('$') == std::string_view::npos) return std::string(value);
        std::string out;
        size_t i = 0;
        while (i < value.size()) {
            if (value[i] != '$') {
                out += value[i++];
                continue;
            }
            size_t j = i + 1;
            while (j < value.size() && is_ident(value[j])) ++j;
            if (j == i + 1) {
                out += value[i++];
                continue;
            }
            const std::string_view ident = value.substr(i + 1, j - i - 1);
            const std::string *rep = nullptr;
            size_t len = ident.size();
            for (; len > 0; --len) {
                const auto it = params.find(ident.substr(0, len));
                if (it != params.end()) {
                    rep = &it->second;
                    break;
                }
            }
            if (!rep)
                throw_scene_error(e.attr_location(attr),
                                  "<{}>: undefined parameter '${}' in {}=\"{}\" (define it with "
                                  "-D {}=... or a <default> tag)",
                                  e.tag, ident, attr, value, ident);
            out += *rep;
            i += 1 + len;
        }
        return out;
    }

    /// Errors if the element has element children or text.
    void check_leaf(const pugi::xml_node &xml, const Context &ctx) {
        for (pugi::xml_node c : xml.children()) {
            if (c.type() == pugi::node_element) {
                const std::string_view tag = c.name();
                if (contains(property_tags, tag))
                    throw_scene_error(node_location(*ctx.file, c),
                                      "property <{}> is not allowed inside <{}>: properties must "
                                      "be nested directly in an object tag (shape, bsdf, ...)",
                                      tag, xml.name());
                throw_scene_error(node_location(*ctx.file, c), "<{}> is not allowed inside <{}>",
                                  tag, xml.name());
            }
            if (c.type() == pugi::node_pcdata || c.type() == pugi::node_cdata)
                unexpected_text(c, xml, ctx);
        }
    }

    [[noreturn]] void unexpected_text(const pugi::xml_node &text, const pugi::xml_node &parent,
                                      const Context &ctx) {
        const std::string_view raw = text.value();
        std::string t(trim(raw));
        if (t.size() > 40) t = t.substr(0, 40) + "...";
        // Point at the first non-blank character of the text.
        ptrdiff_t off = text.offset_debug();
        if (off >= 0) {
            size_t i = size_t(off);
            while (i < ctx.file->text.size() && is_space(ctx.file->text[i])) ++i;
            off = ptrdiff_t(i);
        }
        throw_scene_error(ctx.file->location_at(off), "unexpected text '{}' inside <{}>", t,
                          parent.name());
    }

    // --- Object bodies --------------------------------------------------------------------

    void parse_children(const pugi::xml_node &xml, SceneNode &parent, Context &ctx) {
        for (pugi::xml_node c : xml.children()) {
            const pugi::xml_node_type t = c.type();
            if (t == pugi::node_pcdata || t == pugi::node_cdata) unexpected_text(c, xml, ctx);
            if (t != pugi::node_element) continue;
            const std::string_view tag = c.name();
            if (const auto kind = object_kind_from_tag(tag)) {
                const Element e = element(c, ctx, {"type", "id", "name"});
                auto node = parse_object(e, *kind, ctx);
                add_child(parent, SceneChild{e.get_or("name"), std::move(node), e.location});
            } else if (contains(property_tags, tag)) {
                parse_property(c, parent, ctx);
            } else if (tag == "ref") {
                parse_ref(c, parent, ctx);
            } else if (tag == "alias") {
                const Element e = element(c, ctx, {"id", "as"});
                check_leaf(c, ctx);
                const std::string &id = e.require("id");
                const std::string &as = e.require("as");
                register_id(as, IdEntry{nullptr, id, e.location}, e.attr_location("as"));
                m_alias_order.push_back(as);
            } else if (tag == "default") {
                const Element e = element(c, ctx, {"name", "value"});
                check_leaf(c, ctx);
                const std::string &name = e.require("name");
                const std::string &value = e.require("value", true);
                if (!std::all_of(name.begin(), name.end(), is_ident))
                    throw_scene_error(e.attr_location("name"),
                                      "<default>: invalid parameter name '{}' (use letters, "
                                      "digits and '_')",
                                      name);
                ctx.params.try_emplace(name, value);
            } else if (tag == "include") {
                parse_include(c, parent, ctx);
            } else if (tag == "scene") {
                throw_scene_error(node_location(*ctx.file, c),
                                  "nested <scene> elements are not allowed (use <include>)");
            } else if (contains(transform_ops, tag)) {
                throw_scene_error(node_location(*ctx.file, c),
                                  "<{}> is only allowed inside <transform>", tag);
            } else {
                throw_scene_error(node_location(*ctx.file, c), "unknown tag <{}>; valid tags: {}",
                                  tag, valid_tags_text());
            }
        }
    }

    std::shared_ptr<SceneNode> parse_object(const Element &e, ObjectKind kind, Context &ctx) {
        auto node = std::make_shared<SceneNode>();
        node->kind = kind;
        node->type = e.require("type");
        node->id = e.get_or("id");
        node->location = e.location;
        node->directory = ctx.file->directory;
        node->props = Properties(node->type, e.location);
        node->props.set_id(node->id);
        if (!node->id.empty()) register_id(node->id, IdEntry{node, {}, e.location}, e.location);
        // Parsing, instantiation and destruction all recurse over the nesting, so a
        // pathologically deep file would overflow the stack; real scenes nest a few levels.
        if (m_object_depth >= k_max_object_depth)
            throw_scene_error(e.location, "objects are nested more than {} levels deep",
                              k_max_object_depth);
        ++m_object_depth;
        parse_children(e.xml, *node, ctx);
        --m_object_depth;
        return node;
    }

    void parse_ref(const pugi::xml_node &xml, SceneNode &parent, Context &ctx) {
        const Element e = element(xml, ctx, {"id", "name"});
        check_leaf(xml, ctx);
        const std::string &id = e.require("id");
        add_child(parent, SceneChild{e.get_or("name"), nullptr, e.location, true});
        m_refs.push_back({&parent, parent.children.size() - 1, id, e.attr_location("id")});
    }

    void parse_include(const pugi::xml_node &xml, SceneNode &parent, Context &ctx) {
        const Element e = element(xml, ctx, {"filename"});
        check_leaf(xml, ctx);
        const std::string &name = e.require("filename");
        const SourceLocation loc = e.attr_location("filename");
        const auto found = m_opts.resolver.find(name, ctx.file->directory);
        if (!found)
            throw_scene_error(loc,
                              "<include>: cannot find file '{}' (looked in '{}' and {} search "
                              "path folder(s))",
                              name, ctx.file->directory.string(), m_opts.resolver.paths().size());
        const fs::path key = canonical_key(*found);
        for (size_t i = 0; i < m_include_stack.size(); ++i) {
            if (m_include_stack[i].first != key) continue;
            std::vector<std::string> chain;
            for (size_t j = i; j < m_include_stack.size(); ++j)
                chain.push_back(m_include_stack[j].second);
            chain.push_back(found->string());
            throw_scene_error(loc, "<include>: include cycle: {}", join(chain, " -> "));
        }
        auto file = read_source(*found, found->string(), loc);
        m_include_stack.push_back({key, file->name});
        try {
            parse_document(*file, ctx.params, &parent);
        } catch (const SceneError &err) {
            throw SceneError(err.location(), fmt::format("{}\n  (in the file included at {})",
                                                         err.bare_message(), loc.str()));
        }
        m_include_stack.pop_back();
    }

    // --- Names and ids --------------------------------------------------------------------

    /// Records a property or named child name; an error if the node already has one.
    void reserve_name(SceneNode &node, const std::string &name, const SourceLocation &loc,
                      bool is_child) {
        if (name.empty()) return;
        // The scene root may hold several same-named objects (names are ignored there).
        if (is_child && node.kind == ObjectKind::Scene) return;
        auto &names = m_names[&node];
        const auto [it, inserted] = names.try_emplace(name, loc);
        if (!inserted)
            throw_scene_error(loc, "parameter '{}' of {} is specified twice (first at {})", name,
                              node.describe(), it->second.str());
    }

    void add_child(SceneNode &parent, SceneChild child) {
        reserve_name(parent, child.name, child.location, true);
        parent.children.push_back(std::move(child));
    }

    void register_id(const std::string &id, IdEntry entry, const SourceLocation &loc) {
        const auto it = m_ids.find(id);
        if (it != m_ids.end())
            throw_scene_error(loc, "duplicate id '{}' (first defined at {})", id,
                              it->second.location.str());
        m_ids.emplace(id, std::move(entry));
    }

    void resolve_ids() {
        // Aliases first (they may name other aliases, or objects defined later).
        for (const std::string &as : m_alias_order) {
            IdEntry &alias = m_ids.at(as);
            if (alias.node) continue;
            std::vector<std::string> chain{as};
            const IdEntry *cur = &alias;
            while (!cur->node) {
                const std::string &next = cur->alias_of;
                const auto it = m_ids.find(next);
                if (it == m_ids.end())
                    throw_scene_error(cur->location, "<alias>: unknown id '{}'", next);
                if (std::find(chain.begin(), chain.end(), next) != chain.end()) {
                    chain.push_back(next);
                    throw_scene_error(alias.location, "<alias>: alias cycle: {}",
                                      join(chain, " -> "));
                }
                chain.push_back(next);
                cur = &it->second;
            }
            alias.node = cur->node;
        }
        for (const PendingRef &r : m_refs) {
            const auto it = m_ids.find(r.id);
            if (it == m_ids.end())
                throw_scene_error(r.location, "<ref>: unknown id '{}'", r.id);
            r.parent->children[r.index].node = it->second.node;
        }
    }

    /// Depth-first search over nested children and references: a reference to a node that is
    /// still open (one of its own ancestors, or itself) is a cycle.
    static void check_cycles(SceneNode &root) {
        enum class State { Open, Done };
        std::unordered_map<const SceneNode *, State> state;
        struct Frame {
            const SceneNode *node;
            size_t next;
        };
        std::vector<Frame> stack{{&root, 0}};
        state[&root] = State::Open;
        auto name_of = [](const SceneNode *n) { return n->id.empty() ? n->describe() : n->id; };
        while (!stack.empty()) {
            Frame &f = stack.back();
            if (f.next == f.node->children.size()) {
                state[f.node] = State::Done;
                stack.pop_back();
                continue;
            }
            const SceneChild &c = f.node->children[f.next++];
            const SceneNode *n = c.node.get();
            const auto it = state.find(n);
            if (it == state.end()) {
                state[n] = State::Open;
                stack.push_back({n, 0});
            } else if (it->second == State::Open) {
                std::vector<std::string> chain;
                bool on = false;
                for (const Frame &g : stack) {
                    on = on || g.node == n;
                    if (on) chain.push_back(name_of(g.node));
                }
                chain.push_back(name_of(n));
                throw_scene_error(c.location, "<ref>: reference to '{}' creates a cycle: {}",
                                  n->id, join(chain, " -> "));
            }
        }
    }

    // --- Properties -----------------------------------------------------------------------

    double number(const Element &e, std::string_view attr, std::string_view token,
                  const char *what = "number") {
        const auto v = to_double(token);
        if (!v) {
            const std::string &full = e.get_or(attr);
            if (trim(full) == trim(token))
                throw_scene_error(e.attr_location(attr), "{}: invalid {} '{}' in attribute '{}'",
                                  e.what(), what, std::string(token), attr);
            throw_scene_error(e.attr_location(attr), "{}: invalid {} '{}' in {}=\"{}\"", e.what(),
                              what, std::string(token), attr, full);
        }
        return *v;
    }

    /// Optional attribute holding one number.
    double number_attr(const Element &e, std::string_view attr, double def) {
        const std::string *v = e.get(attr);
        return v ? number(e, attr, *v) : def;
    }

    /// Exactly `n` numbers separated by commas and/or whitespace.
    std::vector<double> numbers(const Element &e, std::string_view attr, size_t n) {
        const std::string &value = e.require(attr, true);
        const auto toks = tokenize(value);
        if (toks.size() != n)
            throw_scene_error(e.attr_location(attr), "{}: expected {} number(s) in {}=\"{}\", got {}",
                              e.what(), n, attr, value, toks.size());
        std::vector<double> out;
        for (auto t : toks) out.push_back(number(e, attr, t));
        return out;
    }

    Vec3 vec3_attr(const Element &e, std::string_view attr) {
        const auto v = numbers(e, attr, 3);
        return {v[0], v[1], v[2]};
    }

    /// x/y/z attributes (each defaulting to `def`) or value="x y z" (or a single uniform value
    /// if `allow_uniform`).
    Vec3 xyz(const Element &e, double def, bool allow_uniform) {
        const bool has_xyz = e.get("x") || e.get("y") || e.get("z");
        if (const std::string *value = e.get("value")) {
            if (has_xyz)
                throw_scene_error(e.attr_location("value"),
                                  "{}: give either x/y/z or value, not both", e.what());
            const auto toks = tokenize(*value);
            if (allow_uniform && toks.size() == 1) {
                const double s = number(e, "value", toks[0]);
                return {s, s, s};
            }
            if (toks.size() != 3)
                throw_scene_error(e.attr_location("value"),
                                  "{}: expected {}3 numbers in value=\"{}\", got {}", e.what(),
                                  allow_uniform ? "1 or " : "", *value, toks.size());
            return {number(e, "value", toks[0]), number(e, "value", toks[1]),
                    number(e, "value", toks[2])};
        }
        return {number_attr(e, "x", def), number_attr(e, "y", def), number_attr(e, "z", def)};
    }

    Spectrum color(const Element &e, bool srgb) {
        const std::string &value = e.require("value");
        const auto toks = tokenize(value);
        auto decode = [&](double v) { return srgb ? srgb_to_linear(v) : v; };
        if (toks.size() == 1 && toks[0].front() == '#') {
            const std::string_view hex = toks[0].substr(1);
            unsigned code = 0;
            const auto [ptr, ec] = std::from_chars(hex.data(), hex.data() + hex.size(), code, 16);
            if (hex.size() != 6 || ec != std::errc() || ptr != hex.data() + hex.size() ||
                !std::all_of(hex.begin(), hex.end(), [](char c) { return std::isxdigit(
                                                                        static_cast<unsigned char>(c)); }))
                throw_scene_error(e.attr_location("value"),
                                  "{}: invalid hex colour '{}' (expected #rrggbb)", e.what(),
                                  value);
            // Hex colours are sRGB-encoded (as on the web).
            return {srgb_to_linear(((code >> 16) & 0xff) / 255.0),
                    srgb_to_linear(((code >> 8) & 0xff) / 255.0),
                    srgb_to_linear((code & 0xff) / 255.0)};
        }
        if (toks.size() == 1) return Spectrum(decode(number(e, "value", toks[0])));
        if (toks.size() == 3)
            return {decode(number(e, "value", toks[0])), decode(number(e, "value", toks[1])),
                    decode(number(e, "value", toks[2]))};
        throw_scene_error(e.attr_location("value"),
                          "{}: expected 1 or 3 numbers or #rrggbb in value=\"{}\", got {} values",
                          e.what(), value, toks.size());
    }

    Spectrum spectrum(const Element &e, const Context &ctx) {
        const std::string *value = e.get("value");
        const std::string *filename = e.get("filename");
        if (value && filename)
            throw_scene_error(e.attr_location("filename"),
                              "{}: give either value or filename, not both", e.what());
        if (filename) {
            const double mean = spd_file_mean(e, *filename, ctx);
            log_warn("{}: {}: spectral data is reduced to its mean value {} (grey) in RGB mode",
                     e.location.str(), e.what(), mean);
            return Spectrum(mean);
        }
        if (!value)
            throw_scene_error(e.location, "<spectrum>: missing required attribute 'value'");
        const auto toks = tokenize(*value);
        const bool sampled = std::any_of(toks.begin(), toks.end(), [](std::string_view t) {
            return t.find(':') != std::string_view::npos;
        });
        if (sampled) {
            double sum = 0;
            for (auto t : toks) {
                const auto parts = tokenize(t, ":");
                if (parts.size() != 2 || std::count(t.begin(), t.end(), ':') != 1)
                    throw_scene_error(e.attr_location("value"),
                                      "{}: invalid wavelength:value pair '{}' in value=\"{}\"",
                                      e.what(), std::string(t), *value);
                const double nm = number(e, "value", parts[0], "wavelength");
                if (!(nm > 0))
                    throw_scene_error(e.attr_location("value"),
                                      "{}: invalid wavelength '{}' in value=\"{}\"", e.what(),
                                      std::string(parts[0]), *value);
                sum += number(e, "value", parts[1]);
            }
            const double mean = sum / double(toks.size());
            log_warn("{}: {}: sampled spectrum is reduced to its mean value {} (grey) in RGB mode",
                     e.location.str(), e.what(), mean);
            return Spectrum(mean);
        }
        if (toks.size() == 1) return Spectrum(number(e, "value", toks[0]));
        if (toks.size() == 3)
            return {number(e, "value", toks[0]), number(e, "value", toks[1]),
                    number(e, "value", toks[2])};
        throw_scene_error(e.attr_location("value"),
                          "{}: expected 1 value, 3 values (RGB) or wavelength:value pairs in "
                          "value=\"{}\", got {} values",
                          e.what(), *value, toks.size());
    }

    double spd_file_mean(const Element &e, const std::string &filename, const Context &ctx) {
        const SourceLocation loc = e.attr_location("filename");
        const auto found = m_opts.resolver.find(filename, ctx.file->directory);
        if (!found) throw_scene_error(loc, "{}: cannot find spectrum file '{}'", e.what(), filename);
        std::ifstream in(*found);
        if (!in) throw_scene_error(loc, "{}: cannot open spectrum file '{}'", e.what(), filename);
        std::string line;
        int line_no = 0;
        double sum = 0;
        size_t count = 0;
        while (std::getline(in, line)) {
            ++line_no;
            std::string_view l = line;
            if (const size_t hash = l.find('#'); hash != std::string_view::npos)
                l = l.substr(0, hash);
            const auto toks = tokenize(l, " \t\r,");
            if (toks.empty()) continue;
            const SourceLocation here{found->string(), line_no, 0};
            std::optional<double> nm, v;
            if (toks.size() == 2) {
                nm = to_double(toks[0]);
                v = to_double(toks[1]);
            }
            if (!nm || !v || !(*nm > 0))
                throw_scene_error(here, "invalid line '{}' in spectrum file (expected "
                                        "'wavelength value')",
                                  std::string(trim(line)));
            sum += *v;
            ++count;
        }
        if (count == 0)
            throw_scene_error(loc, "{}: spectrum file '{}' contains no samples", e.what(),
                              filename);
        return sum / double(count);
    }

    Spectrum blackbody(const Element &e) {
        const std::string &t = e.require("temperature");
        std::string_view tv = trim(t);
        if (!tv.empty() && (tv.back() == 'K' || tv.back() == 'k')) tv.remove_suffix(1);
        const auto temp = to_double(tv);
        if (!temp || !(*temp > 0))
            throw_scene_error(e.attr_location("temperature"),
                              "{}: invalid temperature '{}' (expected kelvins, e.g. \"5000K\")",
                              e.what(), t);
        const double scale = number_attr(e, "scale", 1.0);
        if (!m_warned_blackbody) {
            m_warned_blackbody = true;
            log_warn("{}: <blackbody> is converted to RGB approximately (analytic CIE 1931 fit)",
                     e.location.str());
        }
        return blackbody_to_rgb(*temp) * scale;
    }

    void parse_property(const pugi::xml_node &xml, SceneNode &parent, Context &ctx) {
        const std::string_view tag = xml.name();
        if (tag == "transform") {
            parse_transform(xml, parent, ctx);
            return;
        }
        check_leaf(xml, ctx);
        Element e;
        if (tag == "point" || tag == "vector")
            e = element(xml, ctx, {"name", "x", "y", "z", "value"});
        else if (tag == "rgb" || tag == "srgb")
            e = element(xml, ctx, {"name", "value", "intent"});
        else if (tag == "spectrum")
            e = element(xml, ctx, {"name", "value", "filename", "intent"});
        else if (tag == "blackbody")
            e = element(xml, ctx, {"name", "temperature", "scale"});
        else
            e = element(xml, ctx, {"name", "value"});
        const std::string &name = e.require("name");
        Properties &props = parent.props;
        const SourceLocation &loc = e.location;

        if (tag == "integer") {
            const std::string &v = e.require("value", true);
            int64_t i = 0;
            const IntResult r = to_int64(v, i);
            if (r == IntResult::Overflow)
                throw_scene_error(e.attr_location("value"),
                                  "{}: integer value '{}' is out of range", e.what(), v);
            if (r != IntResult::Ok)
                throw_scene_error(e.attr_location("value"), "{}: invalid integer value '{}'",
                                  e.what(), v);
            reserve_name(parent, name, loc, false);
            props.set_int(name, i, loc);
        } else if (tag == "float") {
            const std::string &v = e.require("value", true);
            const auto f = to_double(v);
            if (!f)
                throw_scene_error(e.attr_location("value"),
                                  "{}: invalid floating-point value '{}'", e.what(), v);
            reserve_name(parent, name, loc, false);
            props.set_float(name, *f, loc);
        } else if (tag == "boolean") {
            const std::string &v = e.require("value", true);
            const std::string_view tv = trim(v);
            bool b = false;
            if (iequals(tv, "true"))
                b = true;
            else if (!iequals(tv, "false"))
                throw_scene_error(e.attr_location("value"),
                                  "{}: invalid boolean value '{}' (expected true or false)",
                                  e.what(), v);
            reserve_name(parent, name, loc, false);
            props.set_bool(name, b, loc);
        } else if (tag == "string") {
            std::string v = e.require("value", true);
            reserve_name(parent, name, loc, false);
            props.set_string(name, std::move(v), loc);
        } else if (tag == "point" || tag == "vector") {
            const Vec3 v = xyz(e, 0.0, false);
            reserve_name(parent, name, loc, false);
            props.set_vector(name, v, loc);
        } else {
            Spectrum s;
            if (tag == "rgb")
                s = color(e, false);
            else if (tag == "srgb")
                s = color(e, true);
            else if (tag == "spectrum")
                s = spectrum(e, ctx);
            else
                s = blackbody(e);
            reserve_name(parent, name, loc, false);
            props.set_spectrum(name, s, loc);
        }
    }

    void parse_transform(const pugi::xml_node &xml, SceneNode &parent, Context &ctx) {
        const Element e = element(xml, ctx, {"name"});
        const std::string &name = e.require("name");
        Transform t;
        for (pugi::xml_node c : xml.children()) {
            const pugi::xml_node_type type = c.type();
            if (type == pugi::node_pcdata || type == pugi::node_cdata)
                unexpected_text(c, xml, ctx);
            if (type != pugi::node_element) continue;
            const std::string_view tag = c.name();
            if (!contains(transform_ops, tag)) {
                if (contains(property_tags, tag))
                    throw_scene_error(node_location(*ctx.file, c),
                                      "property <{}> is not allowed inside <transform>: "
                                      "properties must be nested directly in an object tag "
                                      "(shape, bsdf, ...)",
                                      tag);
                throw_scene_error(node_location(*ctx.file, c),
                                  "<{}> is not allowed inside <transform> (expected translate, "
                                  "rotate, scale, matrix or lookat)",
                                  tag);
            }
            check_leaf(c, ctx);
            t = transform_op(c, tag, ctx) * t;
        }
        reserve_name(parent, name, e.location, false);
        parent.props.set_transform(name, t, e.location);
    }

    Transform transform_op(const pugi::xml_node &xml, std::string_view tag, const Context &ctx) {
        Element e;
        if (tag == "translate")
            e = element(xml, ctx, {"x", "y", "z", "value"});
        else if (tag == "rotate")
            e = element(xml, ctx, {"x", "y", "z", "value", "angle"});
        else if (tag == "scale")
            e = element(xml, ctx, {"x", "y", "z", "value"});
        else if (tag == "matrix")
            e = element(xml, ctx, {"value"});
        else
            e = element(xml, ctx, {"origin", "target", "up"});
        try {
            if (tag == "translate") return Transform::translate(xyz(e, 0.0, false));
            if (tag == "rotate") {
                const Vec3 axis = xyz(e, 0.0, false);
                const double angle = number(e, "angle", e.require("angle", true), "angle");
                return Transform::rotate(axis, angle);
            }
            if (tag == "scale") return Transform::scale(xyz(e, 1.0, true));
            if (tag == "matrix") {
                const auto v = numbers(e, "value", 16);
                Matrix4 m;
                for (int i = 0; i < 4; ++i)
                    for (int j = 0; j < 4; ++j) m.m[i][j] = v[size_t(i * 4 + j)];
                return Transform(m);
            }
            const Vec3 origin = vec3_attr(e, "origin");
            const Vec3 target = vec3_attr(e, "target");
            Vec3 up;
            if (e.get("up")) {
                up = vec3_attr(e, "up");
            } else {
                // No up vector: any direction perpendicular to the view direction.
                const Vec3 d = target - origin;
                Vec3 unused;
                if (norm(d) > 0)
                    coordinate_system(normalize(d), up, unused);
                else
                    up = Vec3(0, 1, 0);
            }
            return Transform::look_at(origin, target, up);
        } catch (const std::invalid_argument &err) {
            std::vector<std::string> attrs;
            for (const auto &[n, v] : e.attrs) attrs.push_back(fmt::format("{}=\"{}\"", n, v));
            throw_scene_error(e.location, "<{} {}>: invalid transformation: {}", tag,
                              join(attrs, " "), err.what());
        }
    }
};

} // namespace

std::shared_ptr<SceneNode> parse_scene_file(const fs::path &file, const ParseOptions &opts) {
    fs::path path = file;
    std::error_code ec;
    if (!fs::is_regular_file(path, ec)) {
        if (auto found = opts.resolver.find(file.string())) path = *found;
        else throw SceneError(SourceLocation{file.string()}, "cannot open scene file");
    }
    auto source = read_source(path, path.string(), SourceLocation{path.string()});
    Parser parser(opts);
    return parser.run(std::move(source), canonical_key(path));
}

std::shared_ptr<SceneNode> parse_scene_string(const std::string &xml,
                                              const std::string &virtual_filename,
                                              const ParseOptions &opts) {
    auto source = std::make_unique<SourceFile>();
    source->name = virtual_filename;
    std::error_code ec;
    fs::path abs = fs::absolute(virtual_filename.empty() ? fs::path("scene.xml")
                                                         : fs::path(virtual_filename),
                                ec);
    source->directory = abs.lexically_normal().parent_path();
    source->text = xml;
    source->index_lines();
    Parser parser(opts);
    return parser.run(std::move(source), canonical_key(abs));
}

} // namespace speculum
