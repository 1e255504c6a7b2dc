// `cezanne warp` and `cezanne edit`: the warped geometry is T of the source
// vertices; the editor's API (token, 400s, latest-wins, cancellation, undo, save
// round trip to the same pixels as `cezanne render`, shading reuse, 500 rapid
// edits, clients that go away) over loopback with cpp-httplib's client.
#include "cezanne/cli/scene_setup.h"
#include "cezanne/edit/frame_image.h"
#include "cezanne/edit/server.h"
#include "cezanne/edit/session.h"
#include "cezanne/edit/warp.h"
#include "cezanne/image/exr.h"
#include "cezanne/raster/tessellate.h"
#include "test_dir.h"

#include <gtest/gtest.h>
#include <httplib.h>
#include <nlohmann/json.hpp>

#include <arpa/inet.h>
#include <netinet/in.h>
#include <sys/socket.h>
#include <sys/wait.h>
#include <unistd.h>

#include <cstdlib>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <map>
#include <sstream>

namespace fs = std::filesystem;
using nlohmann::json;

namespace {

// A small scene: a room-like perspective subset and a fitted, curved subset.
const char* kScene = R"(
[image]
width = 96
height = 64
spp = 2
background = [0.2, 0.2, 0.25]

[camera]
eye = [0, 1, 6]
look_at = [0, 0.5, 0]
fov = 50

[[material]]
name = "red"
color = [0.8, 0.2, 0.1]
specular = 0.3

[[material]]
name = "mirror"
color = [0.5, 0.5, 0.5]
mirror = 0.4

[[light]]
type = "point"
position = [2, 4, 4]
intensity = 0.9

[[light]]
type = "ambient"
color = [0.1, 0.1, 0.1]

[[object]]
name = "floor"
shape = "box"
min = [-3, -0.1, -3]
max = [3, 0, 3]
material = "mirror"

[[object]]
name = "ball"
shape = "sphere"
center = [-0.8, 0.6, 0]
radius = 0.6
material = "red"

[[object]]
name = "crate"
shape = "box"
min = [0.4, 0, -0.5]
max = [1.4, 1, 0.5]
projection = "curved"

[[projection]]
name = "room"
preset = "perspective"

[[projection]]
name = "curved"
preset = "spherical"
n = [-1, -1.5, -2, -2]
)";

fs::path tempDir(const std::string& name) { return cz::testDir("edit-" + name, true); }

fs::path writeScene(const fs::path& dir, const std::string& text = kScene) {
    const fs::path p = dir / "scene.toml";
    std::ofstream(p) << text;
    return p;
}

// Whole-line reads of an ASCII PLY written by writeWarpedPly.
struct Ply {
    std::vector<std::array<double, 3>> v;
    std::vector<std::array<int, 3>> ids;  // objectId instanceId projectionId
};
Ply readPly(const fs::path& p) {
    std::ifstream in(p);
    std::string line;
    size_t nv = 0;
    while (std::getline(in, line) && line != "end_header")
        if (line.rfind("element vertex ", 0) == 0) nv = std::stoul(line.substr(15));
    Ply ply;
    for (size_t i = 0; i < nv; ++i) {
        std::array<double, 3> q{};
        std::array<int, 3> id{};
        in >> q[0] >> q[1] >> q[2] >> id[0] >> id[1] >> id[2];
        ply.v.push_back(q), ply.ids.push_back(id);
    }
    return ply;
}

}  // namespace

TEST(Warp, PlyVerticesAreTOfTheSourceVerticesWithObjectIds) {
    const fs::path dir = tempDir("warp");
    const fs::path scene = writeScene(dir);
    cz::SceneOverrides none;
    auto loaded = cz::loadAndResolve(scene, none);
    const cz::ResolvedScene& rs = loaded->resolved;
    ASSERT_FALSE(rs.projections[1].placement.k == 1.0 && rs.projections[1].placement.cd == cz::Vec2(0.0))
        << "the curved subset should be fitted (a placement that is not the identity)";
    const fs::path out = dir / "warped.ply";
    const std::string cmd = std::string(CZ_BINARY) + " warp --quiet " + scene.string() + " -o " + out.string();
    ASSERT_EQ(std::system(cmd.c_str()), 0);
    const Ply ply = readPly(out);
    ASSERT_FALSE(ply.v.empty());
    // Every corner of every box copy (a base vertex, kept by the tessellation) is
    // in the file at T(p) after its subset's placement, with depth z, and its ids.
    int checked = 0;
    for (int id = 0; id < int(rs.scene->objects.size()); ++id) {
        const cz::Object& obj = rs.scene->objects[size_t(id)];
        if (obj.shape != "box") continue;
        const cz::ResolvedProjection& rp = rs.projections[size_t(obj.projection)];
        const cz::BaseMesh base = cz::eyeSpaceMesh(obj, 0, rs.camera);
        for (const cz::Vec3& p : base.positions) {
            const cz::Vec2 X = rp.placement.apply(rp.model.forward(p));
            bool found = false;
            for (size_t k = 0; k < ply.v.size() && !found; ++k)
                found = ply.v[k][0] == X.x && ply.v[k][1] == X.y && ply.v[k][2] == p.z && ply.ids[k][0] == id &&
                        ply.ids[k][2] == obj.projection;
            EXPECT_TRUE(found) << obj.name << " corner " << p.x << " " << p.y << " " << p.z;
            ++checked;
        }
    }
    EXPECT_EQ(checked, 48);  // two boxes, 24 corner positions each (every face its own four)
    // OBJ: one group per object copy, named after the object.
    const fs::path obj = dir / "warped.obj";
    ASSERT_EQ(std::system((std::string(CZ_BINARY) + " warp --quiet " + scene.string() + " -o " + obj.string()).c_str()), 0);
    std::ifstream in(obj);
    std::stringstream text;
    text << in.rdbuf();
    for (const char* name : {"o floor", "o ball", "o crate", "g crate objectId_2"})
        EXPECT_NE(text.str().find(name), std::string::npos) << name;
    // A bad extension is refused with exit code 2 and nothing written.
    EXPECT_EQ(WEXITSTATUS(std::system((std::string(CZ_BINARY) + " warp --quiet " + scene.string() + " -o " +
                                       (dir / "w.stl").string() + " 2>/dev/null").c_str())), 2);
    EXPECT_FALSE(fs::exists(dir / "w.stl"));
}

namespace {

// A session and its server on a free loopback port, with a client.
struct Editor {
    fs::path dir, scene;
    std::unique_ptr<cz::EditSession> session;
    std::unique_ptr<cz::EditServer> server;
    int port = 0;
    httplib::Headers auth;

    explicit Editor(const std::string& name, const std::string& text = kScene,
                    const cz::EditSession::Options& options = {}) {
        dir = tempDir(name);
        scene = writeScene(dir, text);
        session = std::make_unique<cz::EditSession>(scene, options);
        server = std::make_unique<cz::EditServer>(*session, cz::randomToken());
        port = server->bind("127.0.0.1", 0);
        server->start();
        auth = {{"X-Cezanne-Token", server->token()}};
    }
    ~Editor() {
        server->stop();
        server.reset();
        session.reset();
        fs::remove_all(dir);
    }
    httplib::Client client() const {
        httplib::Client c("127.0.0.1", port);
        c.set_read_timeout(20, 0);
        return c;
    }
    httplib::Result post(const std::string& path, const json& body) const {
        return client().Post(path.c_str(), auth, body.dump(), "application/json");
    }
    // Waits for the final frame of `version` or later.
    std::shared_ptr<const cz::EditFrame> finalFrame(uint64_t version) const {
        return session->frame(version, true, 0, std::chrono::seconds(60));
    }
    uint64_t editOk(const json& set) const {
        auto r = post("/api/edit", {{"set", set}});
        EXPECT_TRUE(r);
        if (!r) return 0;
        EXPECT_EQ(r->status, 200) << r->body;
        return json::parse(r->body)["version"].get<uint64_t>();
    }
};

bool samePixels(const cz::Image& a, const cz::Image& b, std::string* why) {
    if (a.width != b.width || a.height != b.height) {
        *why = "size differs";
        return false;
    }
    for (size_t i = 0; i < a.pixels.size(); ++i)
        if (std::memcmp(&a.pixels[i], &b.pixels[i], sizeof(cz::Pixel)) != 0) {
            *why = "pixel " + std::to_string(i) + " differs: R " + std::to_string(a.pixels[i].r) + " vs " +
                   std::to_string(b.pixels[i].r);
            return false;
        }
    return true;
}

// `cezanne render` of `scene` read back.
cz::Image renderWithCli(const fs::path& scene, const fs::path& exr) {
    const std::string cmd = std::string(CZ_BINARY) + " render --quiet " + scene.string() + " -o " + exr.string();
    EXPECT_EQ(std::system(cmd.c_str()), 0);
    return cz::readRender(exr).image;
}

}  // namespace

TEST(EditServer, EveryRequestNeedsTheToken) {
    Editor ed("token");
    auto c = ed.client();
    for (const char* path : {"/", "/api/scene", "/api/frame", "/api/status", "/api/warp"}) {
        auto r = c.Get(path);
        ASSERT_TRUE(r);
        EXPECT_EQ(r->status, 403) << path;
        r = c.Get(path, {{"X-Cezanne-Token", "0123456789abcdef0123456789abcdef"}});
        ASSERT_TRUE(r);
        EXPECT_EQ(r->status, 403) << path;
    }
    auto r = c.Post("/api/edit", R"({"set": {"image.width": 32}})", "application/json");
    ASSERT_TRUE(r);
    EXPECT_EQ(r->status, 403);
    r = c.Post("/api/save", "{}", "application/json");
    ASSERT_TRUE(r);
    EXPECT_EQ(r->status, 403);
    EXPECT_EQ(ed.session->stats().edits, 0u);
    // With it, as a header or in the query (the printed URL).
    r = c.Get(("/?token=" + ed.server->token()).c_str());
    ASSERT_TRUE(r);
    EXPECT_EQ(r->status, 200);
    for (const char* tag : {"n-curve", "c-curve", "preview", "transform", "save", "undo", "objects"})
        EXPECT_NE(r->body.find(std::string("data-test=\"") + tag + "\""), std::string::npos) << tag;
    EXPECT_EQ(r->body.find("<!--SCRIPT-->"), std::string::npos) << "the script is inlined";
    EXPECT_EQ(r->body.find("http://"), std::string::npos) << "nothing fetched from elsewhere";
    r = c.Get("/api/scene", ed.auth);
    ASSERT_TRUE(r);
    EXPECT_EQ(r->status, 200);
    const json scene = json::parse(r->body);
    EXPECT_EQ(scene["projections"].size(), 2u);
    EXPECT_EQ(scene["projections"][1]["n"][2], -2.0);
    EXPECT_EQ(scene["projections"][1]["curves"]["n"].size(), 65u);
}

TEST(EditServer, MalformedAndInvalidEditsAre400AndThePictureStays) {
    Editor ed("bad");
    const auto first = ed.finalFrame(1);
    ASSERT_TRUE(first);
    auto c = ed.client();
    const std::vector<std::string> bodies = {
        "not json", "[1, 2]", R"({"set": 5})", R"({"set": {}})", R"({"set": {"": 1}})",
        R"({"set": {"a..b": 1}})", R"({"set": {"object.99.name": "x"}})",
        R"({"set": {"image.width.x": 1}})", R"({"change": {}})", std::string(5000, '['),
    };
    for (const std::string& b : bodies) {
        auto r = c.Post("/api/edit", ed.auth, b, "application/json");
        ASSERT_TRUE(r) << b.substr(0, 40);
        EXPECT_EQ(r->status, 400) << b.substr(0, 40) << ": " << r->body;
        EXPECT_TRUE(json::parse(r->body).contains("error"));
    }
    // A body of nested brackets is refused by its depth, before the JSON parser.
    auto deep = c.Post("/api/edit", ed.auth, std::string(100000, '[') + std::string(100000, ']'), "application/json");
    ASSERT_TRUE(deep);
    EXPECT_EQ(deep->status, 400);
    EXPECT_NE(json::parse(deep->body)["error"].get<std::string>().find("nested 100000 deep"), std::string::npos)
        << deep->body;
    // Invalid scenes: the parser's own message, naming file, key and what was expected.
    auto r = ed.post("/api/edit", {{"set", {{"projection.1.surface", {{"kind", "plane"}, {"distance", -1}}}}}});
    ASSERT_TRUE(r);
    EXPECT_EQ(r->status, 400);
    const std::string msg = json::parse(r->body)["error"];
    EXPECT_NE(msg.find(ed.scene.string()), std::string::npos) << msg;
    EXPECT_NE(msg.find("distance"), std::string::npos) << msg;
    EXPECT_NE(msg.find("> 0"), std::string::npos) << msg;
    EXPECT_EQ(json::parse(r->body)["message"], "cezanne: error: " + msg);
    r = ed.post("/api/edit", {{"set", {{"projection.1.n", "steep"}}}});
    ASSERT_TRUE(r);
    EXPECT_EQ(r->status, 400);
    r = ed.post("/api/edit", {{"set", {{"projection.0.skew", {0.1, 0.1, -1}}}}});
    ASSERT_TRUE(r);
    EXPECT_EQ(r->status, 400);
    r = ed.post("/api/view", {{"view", "x-ray"}});
    ASSERT_TRUE(r);
    EXPECT_EQ(r->status, 400);
    auto f = c.Get("/api/frame?version=abc", ed.auth);
    ASSERT_TRUE(f);
    EXPECT_EQ(f->status, 400);
    // Nothing changed: same version, same picture.
    EXPECT_EQ(ed.session->version(), 1u);
    EXPECT_EQ(ed.session->stats().refused, 3u);
    f = c.Get("/api/frame", ed.auth);
    ASSERT_TRUE(f);
    EXPECT_EQ(f->status, 200);
    EXPECT_EQ(f->get_header_value("X-Cezanne-Seq"), std::to_string(first->seq));
    EXPECT_EQ(f->body, first->png());
}

TEST(EditServer, FramesComeAsPreviewsThenFinalAsPng) {
    Editor ed("frames");
    const uint64_t v = ed.editOk({{"projection.1.n", {-1, -2, -2.5, -3}}});
    auto c = ed.client();
    // The server waits at most 10 s a request: ask again on a slow machine.
    auto getFinal = [&] {
        return c.Get(("/api/frame?final=1&wait=10000&version=" + std::to_string(v)).c_str(), ed.auth);
    };
    auto r = getFinal();
    for (int k = 0; k < 12 && r && r->get_header_value("X-Cezanne-Final") != "1"; ++k) r = getFinal();
    ASSERT_EQ(r->status, 200);
    EXPECT_EQ(r->get_header_value("Content-Type"), "image/png");
    EXPECT_EQ(r->body.substr(1, 3), "PNG");
    EXPECT_EQ(r->get_header_value("X-Cezanne-Version"), std::to_string(v));
    EXPECT_EQ(r->get_header_value("X-Cezanne-Final"), "1");
    EXPECT_EQ(r->get_header_value("X-Cezanne-Stage"), "2");  // 48x32, 96x64 1 spp, 96x64 2 spp
    const auto f = ed.session->frame(v, true, 0, std::chrono::seconds(1));
    EXPECT_EQ(f->width, 96);
    EXPECT_EQ(f->height, 64);
    EXPECT_EQ(r->body, f->png());
    // The same frame as raw RGB (what the page takes): width x height x 3 bytes,
    // the pixels the PNG holds.
    auto raw = c.Get(("/api/frame?format=rgb&seq=" + std::to_string(f->seq - 1)).c_str(), ed.auth);
    ASSERT_TRUE(raw);
    ASSERT_EQ(raw->status, 200);
    EXPECT_EQ(raw->get_header_value("Content-Type"), "application/octet-stream");
    EXPECT_EQ(raw->get_header_value("X-Cezanne-Width"), "96");
    EXPECT_EQ(raw->get_header_value("X-Cezanne-Height"), "64");
    ASSERT_EQ(raw->body.size(), size_t(96 * 64 * 3));
    EXPECT_EQ(raw->body, std::string(f->rgb.begin(), f->rgb.end()));
    EXPECT_EQ(cz::encodePng(f->rgb, 96, 64), r->body);
    // A channel view.
    r = ed.post("/api/view", {{"view", "z"}});
    ASSERT_TRUE(r);
    const uint64_t vz = json::parse(r->body)["version"];
    const auto fz = ed.finalFrame(vz);
    ASSERT_TRUE(fz);
    EXPECT_EQ(fz->view, "z");
    EXPECT_NE(fz->png(), f->png());
}

TEST(EditServer, LatestWinsOnlyTheLastOfManyEditsIsRendered) {
    Editor ed("latest");
    ASSERT_TRUE(ed.finalFrame(1));
    const auto before = ed.session->stats();
    ed.session->hold(true);
    uint64_t last = 0;
    for (int k = 0; k < 10; ++k) last = ed.editOk({{"projection.1.n", {-1, -1 - 0.1 * k, -2, -2}}});
    ed.session->hold(false);
    const auto f = ed.finalFrame(last);
    ASSERT_TRUE(f);
    EXPECT_EQ(f->version, last);
    const auto after = ed.session->stats();
    EXPECT_EQ(after.renders - before.renders, 3u) << "one version's three stages, not ten versions'";
}

TEST(EditServer, ANewEditCancelsTheRenderInProgress) {
    Editor ed("cancel");
    ASSERT_TRUE(ed.finalFrame(1));
    // A large render, then an edit while it runs; a few tries in case one ends first.
    uint64_t last = 0;
    for (int attempt = 0; attempt < 5 && ed.session->stats().cancelled == 0; ++attempt) {
        const uint64_t renders = ed.session->stats().renders;
        ed.editOk({{"image.width", 1600 + attempt}, {"image.height", 1200}, {"image.spp", 4}});
        while (ed.session->stats().renders == renders) std::this_thread::sleep_for(std::chrono::microseconds(200));
        last = ed.editOk({{"image.width", 96}, {"image.height", 64}, {"image.spp", 2}});
    }
    EXPECT_GE(ed.session->stats().cancelled, 1u);
    const auto f = ed.finalFrame(last);
    ASSERT_TRUE(f);
    EXPECT_EQ(f->width, 96);
}

TEST(EditServer, UndoRedo) {
    Editor ed("undo");
    auto c = ed.client();
    auto r = ed.post("/api/undo", json::object());
    ASSERT_TRUE(r);
    EXPECT_EQ(r->status, 409);
    ed.editOk({{"projection.1.n", {0.5, 0.5, 0.5, 0.5}}});
    auto n1 = [&] { return json::parse(c.Get("/api/scene", ed.auth)->body)["projections"][1]["n"][0].get<double>(); };
    EXPECT_EQ(n1(), 0.5);
    r = ed.post("/api/undo", json::object());
    ASSERT_TRUE(r);
    EXPECT_EQ(r->status, 200);
    EXPECT_EQ(n1(), -1.0);
    r = ed.post("/api/redo", json::object());
    ASSERT_TRUE(r);
    EXPECT_EQ(r->status, 200);
    EXPECT_EQ(n1(), 0.5);
    r = ed.post("/api/redo", json::object());
    ASSERT_TRUE(r);
    EXPECT_EQ(r->status, 409);
    // The moves of a drag after its first merge into one undo step.
    ed.editOk({{"projection.1.n", {0.6, 0.5, 0.5, 0.5}}});
    for (double v : {0.7, 0.8, 0.9}) {
        auto m = ed.post("/api/edit", {{"set", {{"projection.1.n", {v, 0.5, 0.5, 0.5}}}}, {"merge", true}});
        ASSERT_TRUE(m);
        EXPECT_EQ(m->status, 200);
    }
    EXPECT_EQ(n1(), 0.9);
    ASSERT_EQ(ed.post("/api/undo", json::object())->status, 200);
    EXPECT_EQ(n1(), 0.5);
}

TEST(EditServer, SavedSceneRendersToTheEditorsFinalFrameAndReshadingMatches) {
    Editor ed("save");
    const uint64_t v = ed.editOk({{"projection.1.n", {-1, -1.8, -2.2, -2.4}}, {"object.1.center", {-0.7, 0.6, 0.1}}});
    ASSERT_TRUE(ed.finalFrame(v));
    uint64_t fv = 0;
    auto img = ed.session->lastFinalImage(&fv);
    ASSERT_TRUE(img);
    ASSERT_EQ(fv, v);
    auto r = ed.post("/api/save", {{"file", "saved.toml"}});
    ASSERT_TRUE(r);
    ASSERT_EQ(r->status, 200) << r->body;
    const fs::path saved = ed.dir / "saved.toml";
    EXPECT_EQ(json::parse(r->body)["path"], saved.string());
    std::string why;
    EXPECT_TRUE(samePixels(*img, renderWithCli(saved, ed.dir / "saved.exr"), &why)) << why;

    // A material and light edit: reshaded from the cached shading inputs, not
    // traced again, and still the pixels `cezanne render` gives.
    const uint64_t v2 = ed.editOk({{"material.0.color", {0.1, 0.7, 0.3}}, {"light.0.intensity", 1.3},
                                   {"material.1.mirror", 0.7}});
    const auto f2 = ed.finalFrame(v2);
    ASSERT_TRUE(f2);
    EXPECT_TRUE(f2->reshaded);
    img = ed.session->lastFinalImage(&fv);
    ASSERT_EQ(fv, v2);
    r = ed.post("/api/save", {{"file", "saved.toml"}});  // a file this session made: may be saved again
    ASSERT_TRUE(r);
    ASSERT_EQ(r->status, 200) << r->body;
    const cz::Image reshadedCli = renderWithCli(saved, ed.dir / "saved2.exr");
    EXPECT_TRUE(samePixels(*img, reshadedCli, &why)) << why;
    std::string differs;
    EXPECT_FALSE(samePixels(*img, cz::readRender(ed.dir / "saved.exr").image, &differs)) << "the edit showed";

    // Safety: only the scene's own file or a new plain file in its folder.
    std::ofstream(ed.dir / "other.toml") << "# someone else's\n";
    for (const char* bad : {"../escape.toml", "sub/x.toml", ".hidden.toml", "x.txt", "/tmp/abs.toml"}) {
        r = ed.post("/api/save", {{"file", bad}});
        ASSERT_TRUE(r);
        EXPECT_EQ(r->status, 400) << bad;
    }
    r = ed.post("/api/save", {{"file", "other.toml"}});
    ASSERT_TRUE(r);
    EXPECT_EQ(r->status, 409);
    EXPECT_FALSE(fs::exists(ed.dir.parent_path() / "escape.toml"));
    // The scene's own file, atomically: it parses and renders the same.
    r = ed.post("/api/save", json::object());
    ASSERT_TRUE(r);
    ASSERT_EQ(r->status, 200);
    EXPECT_TRUE(samePixels(*img, renderWithCli(ed.scene, ed.dir / "own.exr"), &why)) << why;
    for (const auto& e : fs::directory_iterator(ed.dir))
        EXPECT_EQ(e.path().filename().string().find(".tmp"), std::string::npos) << e.path();
}

TEST(EditServer, Survives500RapidEditsAndClientsThatGoAway) {
    Editor ed("rapid");
    auto c = ed.client();
    uint64_t last = 0;
    int ok = 0, refused = 0;
    for (int k = 0; k < 500; ++k) {
        json set = k % 5 == 4 ? json{{"projection.1.surface", {{"kind", "sphere"}, {"radius", -1}}}}
                              : json{{"projection.1.n", {-1, -1 - 0.002 * k, -2, -2}}};
        auto r = c.Post("/api/edit", ed.auth, json{{"set", set}}.dump(), "application/json");
        ASSERT_TRUE(r) << k;
        if (r->status == 200) {
            ++ok, last = json::parse(r->body)["version"];
        } else {
            ++refused;
            EXPECT_EQ(r->status, 400);
        }
    }
    EXPECT_EQ(ok, 400);
    EXPECT_EQ(refused, 100);
    // Clients that leave: mid-request, and while waiting for a frame.
    auto rawConnect = [&] {
        const int s = ::socket(AF_INET, SOCK_STREAM, 0);
        sockaddr_in a{};
        a.sin_family = AF_INET;
        a.sin_port = htons(uint16_t(ed.port));
        a.sin_addr.s_addr = htonl(INADDR_LOOPBACK);
        EXPECT_EQ(::connect(s, reinterpret_cast<sockaddr*>(&a), sizeof a), 0);
        return s;
    };
    for (int k = 0; k < 20; ++k) {
        int s = rawConnect();
        const std::string half = "POST /api/edit HTTP/1.1\r\nHost: x\r\nX-Cezanne-Token: " + ed.server->token() +
                                 "\r\nContent-Length: 5000\r\n\r\n{\"set\": {\"proj";
        ASSERT_GT(::send(s, half.data(), half.size(), MSG_NOSIGNAL), 0);
        ::close(s);
        s = rawConnect();
        const std::string poll = "GET /api/frame?wait=2000&seq=999999&token=" + ed.server->token() +
                                 " HTTP/1.1\r\nHost: x\r\n\r\n";
        ASSERT_GT(::send(s, poll.data(), poll.size(), MSG_NOSIGNAL), 0);
        ::close(s);
    }
    const auto f = ed.finalFrame(last);
    ASSERT_TRUE(f);
    EXPECT_EQ(f->version, last);
    auto r = c.Get("/api/scene", ed.auth);
    ASSERT_TRUE(r);
    EXPECT_EQ(r->status, 200);
    EXPECT_NEAR(json::parse(r->body)["projections"][1]["n"][1].get<double>(), -1 - 0.002 * 498, 1e-12);
    r = c.Get("/api/warp", ed.auth);
    ASSERT_TRUE(r);
    EXPECT_EQ(r->status, 200);
    EXPECT_EQ(json::parse(r->body)["pieces"].size(), 3u);
}

// The Embree scene kept across edits that leave the geometry alone, and each
// subset's fit kept while its inputs stay: every final frame has the bytes of a
// session that builds and fits every version from scratch.
TEST(EditServer, KeptEmbreeSceneAndFitsGiveTheBytesOfAFreshBuild) {
    Editor kept("reuse");
    cz::EditSession::Options fresh;
    fresh.reuse = false;
    Editor scratch("scratch", kScene, fresh);
    struct Step {
        json set;
        bool embreeKept;
        int fitsKept, fitsMade;
    };
    ASSERT_TRUE(kept.finalFrame(1) && scratch.finalFrame(1));  // the first version's render, before the counts
    const std::vector<Step> steps = {
        {{{"projection.0.n", {-1, -1.3, -1.6, -1.8}}}, true, 0, 1},  // the default projection: refit
        {{{"image.background", {0.3, 0.2, 0.2}}}, true, 1, 0},        // neither geometry nor fit inputs
        {{{"object.1.center", {-0.9, 0.6, 0.2}}}, false, 1, 0},       // subset 0 moved: rebuilt, fit kept
        {{{"projection.1.n", {-1, -1.2, -2, -2.5}}}, true, 0, 1},     // the fitted projection: refit
        {{{"object.2.translate", {0.1, 0, 0}}}, false, 0, 1},         // subset 1 moved: rebuilt, refit
    };
    for (size_t k = 0; k < steps.size(); ++k) {
        const cz::SessionStats before = kept.session->stats();
        const uint64_t va = kept.editOk(steps[k].set), vb = scratch.editOk(steps[k].set);
        const auto fa = kept.finalFrame(va), fb = scratch.finalFrame(vb);
        ASSERT_TRUE(fa && fb) << k;
        ASSERT_EQ(fa->version, va) << k;
        const cz::SessionStats after = kept.session->stats();
        EXPECT_EQ(after.embreeKept - before.embreeKept, steps[k].embreeKept ? 1u : 0u) << k;
        EXPECT_EQ(after.embreeBuilds - before.embreeBuilds, steps[k].embreeKept ? 0u : 1u) << k;
        EXPECT_EQ(after.fitsKept - before.fitsKept, uint64_t(steps[k].fitsKept)) << k;
        EXPECT_EQ(after.fitsMade - before.fitsMade, uint64_t(steps[k].fitsMade)) << k;
        uint64_t ia = 0, ib = 0;
        const auto a = kept.session->lastFinalImage(&ia), b = scratch.session->lastFinalImage(&ib);
        ASSERT_TRUE(a && b) << k;
        ASSERT_EQ(ia, va) << k;
        ASSERT_EQ(ib, vb) << k;
        std::string why;
        EXPECT_TRUE(samePixels(*a, *b, &why)) << "step " << k << ": " << why;
    }
    EXPECT_EQ(scratch.session->stats().embreeKept, 0u);
    EXPECT_EQ(scratch.session->stats().fitsKept, 0u);
}

// An invalid edit is refused with the very line `cezanne check` prints for the
// file Save would have written (only the file's name differs), and the picture stays.
TEST(EditServer, AnInvalidEditGetsTheMessageOfCheckAndThePictureStays) {
    Editor ed("checkmsg");
    const auto first = ed.finalFrame(1);
    ASSERT_TRUE(first);
    // The same document with a valid distance, saved: its text differs from the
    // refused one's only in the number.
    const uint64_t v = ed.editOk({{"projection.1.surface", {{"kind", "plane"}, {"distance", 1.5}}}});
    const auto good = ed.finalFrame(v);
    ASSERT_TRUE(good);
    auto r = ed.post("/api/save", {{"file", "valid.toml"}});
    ASSERT_TRUE(r);
    ASSERT_EQ(r->status, 200) << r->body;
    std::ifstream in(ed.dir / "valid.toml");
    std::string text((std::istreambuf_iterator<char>(in)), std::istreambuf_iterator<char>());
    const size_t at = text.find("distance = 1.5");
    ASSERT_NE(at, std::string::npos) << text;
    text.replace(at, 14, "distance = -1.5");
    const fs::path bad = ed.dir / "bad.toml";
    std::ofstream(bad) << text;
    const fs::path err = ed.dir / "check.err";
    const std::string cmd = std::string(CZ_BINARY) + " check " + bad.string() + " > /dev/null 2> " + err.string();
    EXPECT_EQ(WEXITSTATUS(std::system(cmd.c_str())), 2);
    std::ifstream ein(err);
    std::string checkLine;
    std::getline(ein, checkLine);

    r = ed.post("/api/edit", {{"set", {{"projection.1.surface", {{"kind", "plane"}, {"distance", -1.5}}}}}});
    ASSERT_TRUE(r);
    EXPECT_EQ(r->status, 400);
    std::string message = json::parse(r->body)["message"];
    const size_t file = message.find(ed.scene.string());
    ASSERT_NE(file, std::string::npos) << message;
    message.replace(file, ed.scene.string().size(), bad.string());
    EXPECT_EQ(message, checkLine);
    // The last good picture is still the one served.
    EXPECT_EQ(ed.session->version(), v);
    auto f = ed.client().Get("/api/frame", ed.auth);
    ASSERT_TRUE(f);
    EXPECT_EQ(f->status, 200);
    EXPECT_EQ(f->get_header_value("X-Cezanne-Seq"), std::to_string(good->seq));
    EXPECT_EQ(f->body, good->png());
}
