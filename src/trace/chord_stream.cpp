// The lean path of the tracer: rays whose chords are known in advance, as streams.
#include "cezanne/trace/chord_stream.h"

#include <algorithm>

namespace cz {

// Field by field into the grown array: a braced temporary copied in stalls on
// store forwarding.
void ChordStream::addPlanned(uint32_t sample, const Vec2& X, const Vec2& uv, uint32_t first,
                             uint32_t count, double onward) {
    Ray& r = rays_.emplace_back();
    r.X = X, r.uv = uv, r.onward = onward;
    r.sample = sample, r.next = first, r.end = first + count, r.chords = 0, r.loaded = r.hasB = false;
    r.traced = r.joined = false;
}

void ChordStream::trace(const Subset& s, const std::vector<SlabEnds>& slabs, WarpedRayHit* out,
                        std::vector<Refine>& toRefine, std::vector<Onward>& toOnward) {
    const Projection& proj = *s.proj;
    // A planned ray's point at one end of a slab on a curved surface, guessed
    // from the bundle's surface depths and checked; false: the ray walks.
    auto curvePoint = [&](const Ray& ray, const BundleWeights& w, const Projection::DepthTerms& t,
                          const std::array<double, kBundle>& l, Vec3& p) {
        // inverseFromSurfaceDepth (warped_ray.h) with its guess test written out:
        // through the whole helper this render ran 6-10% slower (still life, sphere
        // n blend, 1 thread). A miss (0.06% of ends) is finished as the planner's.
        const double logZs = bundleInterpolate(l, w);
        const Projection::SurfacePoint sp = proj.pointFromSurfaceDepth(t, ray.X, logZs);
        if (sp.inv.ok() && landsWithin(sp, s.metric->pixels(ray.X - t.c), kGuessBudget * s.tol)) {
            p = sp.inv.p;
            return true;
        }
        const DepthInverse d = finishFromSurfaceDepth(proj, t, ray.X, logZs, sp);
        p = d.inv.p;
        return d.inv.ok();
    };
    if (!s.curved) {
        constexpr int S = SlabEnds::kClearCells;
        for (Ray& ray : rays_) {
            const int i = std::clamp(int(ray.uv.x * S), 0, S - 1), j = std::clamp(int(ray.uv.y * S), 0, S - 1);
            ray.cell = uint8_t(i + S * j);
        }
    }
    active_.resize(rays_.size());
    for (size_t k = 0; k < rays_.size(); ++k) active_[k] = uint32_t(k);
    stream_.resize(rays_.size());
    while (!active_.empty()) {
        // Each ray's next chord that can reach the subset's box (as the walker's
        // nextChord: one clear of it cannot hit).
        still_.clear();
        for (uint32_t r : active_) {
            Ray& ray = rays_[r];
            BundleWeights w;  // a curved plan's interpolation at this ray
            if (s.curved) w = BundleWeights(ray.uv);
            bool walks = false;
            double walkFrom = 0.0;  // where a ray that walks takes up its walk: the slab it could not take
            for (;;) {
                if (!ray.loaded) {
                    if (ray.next == ray.end) break;
                    const SlabEnds& e = slabs[ray.next];
                    // Where slabs meet, the last chord's far end is this one's near end.
                    const bool shared = ray.hasB && slabs[ray.next - 1].zb == e.za;
                    if (!s.curved) {
                        // The ray's cell clear of the geometry over the slab: on.
                        if (e.clearCells >> ray.cell & 1u) {
                            ray.hasB = false;
                            ++ray.next;
                            continue;
                        }
                        ray.a = shared ? ray.b : proj.planeInverse(e.ta, ray.X, e.za);
                        ray.b = proj.planeInverse(e.tb, ray.X, e.zb);
                    } else {
                        // Clear of the geometry on the bundle's guess: on, with no end solved.
                        const Vec3 ga = shared ? ray.b : bundleInterpolate(e.ea->p, w);
                        const Vec3 gb = bundleInterpolate(e.eb->p, w);
                        if (chordClear(*s.bounds, ga, gb, std::max(e.ea->pad, e.eb->pad))) {
                            ray.hasB = false;
                            ++ray.next;
                            continue;
                        }
                        if (e.certified(proj, *s.metric, s.tol)) {
                            // A certified slab: the ends interpolated are the chord's.
                            ray.a = shared ? ray.b : bundleInterpolate(e.pa, w);
                            ray.b = bundleInterpolate(e.pb, w);
                        } else {
                            if (shared) ray.a = ray.b;
                            walks = (!shared && !curvePoint(ray, w, e.da, e.ea->logZs, ray.a)) ||
                                    !curvePoint(ray, w, e.db, e.eb->logZs, ray.b);
                            if (walks) {
                                walkFrom = e.za;
                                break;
                            }
                        }
                    }
                    ray.joined = shared && ray.traced;
                    ray.hasB = true;
                    ++ray.next;
                    ray.loaded = true;
                }
                if (!chordClear(*s.bounds, ray.a, ray.b)) {
                    // On a curved surface the plan's trust is the bundle's: check
                    // this ray's chord (docs/projection.md's chord error). A bent
                    // chord's three points give its shift (chordShift).
                    const SlabEnds& e = slabs[ray.next - 1];
                    const Vec3 lastEnd = ray.shift.b;
                    if (s.curved && e.certifiedAlready()) {
                        // Certified (planBlocks): the shift interpolated, no test.
                        ray.shift.a = bundleInterpolate(e.shiftA, w);
                        ray.shift.b = bundleInterpolate(e.shiftB, w);
                    } else if (s.curved) {
                        walks = e.curvedChord(proj, ray.X, ray.a, ray.b, *s.metric, s.tol, !ray.joined,
                                              ray.shift) > s.tol;
                        walkFrom = e.za;
                    } else {
                        // A plane: T is a scaling by g at each depth, J = g I, and
                        // the mean error is the corners' blend (SlabEnds::mean).
                        const Vec2 mean = bilinear(e.mean[0], e.mean[1], e.mean[2], e.mean[3], ray.uv.x, ray.uv.y);
                        if (e.sameShiftTest) {  // chordShifts' result, its tests known to hold
                            ray.shift.a = ray.joined ? Vec3(0.0) : Vec3(-(e.fa * mean.x), -(e.fa * mean.y), 0.0);
                            ray.shift.b = Vec3(-(e.fb * mean.x), -(e.fb * mean.y), 0.0);
                        } else {
                            auto jacobianAt = [&](int end, const Vec3&) {
                                const Projection::PlaneTerms& t = end ? e.tb : e.ta;
                                return Mat2(t.identity ? 1.0 : t.g);
                            };
                            ray.shift = chordShifts(ray.a, ray.b, mean, jacobianAt, !ray.joined);
                        }
                    }
                    // On from where the chord traced last ended, as the walker
                    // (no gap for a surface to slip through).
                    if (ray.joined) ray.shift.a = lastEnd;
                    ray.traced = true;
                    break;
                }
                ray.traced = false;
                ray.loaded = false;
            }
            // A ray that cannot take a slab walks on its own from that slab's near
            // depth: it missed every chord before it (each one clear of the
            // geometry or traced and within tol), so the walk need not go over
            // them again.
            if (walks) {
                toOnward.push_back({ray.sample, walkFrom, ray.chords});
                continue;
            }
            if (!ray.loaded && ray.onward < kInf) {  // past the plan's end at a fold: on alone
                toOnward.push_back({ray.sample, ray.onward, ray.chords});
                continue;
            }
            if (!ray.loaded) {  // walked to the end: a miss
                WarpedRayHit& h = out[ray.sample];
                h = WarpedRayHit{};
                h.chords = h.rays = ray.chords;
                continue;
            }
            const Vec3 org = ray.a + ray.shift.a;
            EmbreeScene::setSegment(stream_[still_.size()], org, ray.b + ray.shift.b - org, s.tfar);
            ++ray.chords;
            still_.push_back(r);
        }
        if (still_.empty()) break;
        s.scene->intersectStream(s.index, stream_.data(), still_.size());
        active_.clear();
        for (size_t c = 0; c < still_.size(); ++c) {
            Ray& ray = rays_[still_[c]];
            SegmentHit hit;
            if (!s.scene->decode(s.index, stream_[c], hit)) {
                ray.loaded = false;
                active_.push_back(still_[c]);
                continue;
            }
            // The walker's acceptance test (refineStep): within tol, or refine.
            const HitTest test =
                testHit(proj, *s.metric, ray.X, ray.a + ray.shift.a, ray.b + ray.shift.b, hit.t, s.tol);
            if (!test.accepted) {
                Refine& rf = toRefine.emplace_back(
                    Refine{ray.sample, ray.next, ray.end, ray.a, ray.b, ray.shift, hit, ray.chords});
                // The walker refines on the curve: a certified chord's ends solved now
                // (few rays refine), its shift taken so that it is the chord traced.
                if (s.curved && slabs[ray.next - 1].certifiedAlready()) {
                    const SlabEnds& e = slabs[ray.next - 1];
                    const BundleWeights w(ray.uv);
                    Vec3 qa, qb;
                    if (curvePoint(ray, w, e.da, e.ea->logZs, qa) && curvePoint(ray, w, e.db, e.eb->logZs, qb)) {
                        rf.shift = {ray.a + ray.shift.a - qa, ray.b + ray.shift.b - qb};
                        rf.a = qa, rf.b = qb;
                    }
                }
                continue;
            }
            WarpedRayHit& h = out[ray.sample];
            h = WarpedRayHit{};
            recordHit(h, hit, test, ray.a, ray.b);
            h.chords = h.rays = ray.chords;
            // Flagged as the walk flags a ray whose curve ends at a fold before z1.
            if (ray.onward < kInf && proj.inverse(ray.X, s.z1).status == InverseStatus::Fold) h.flags |= kFlagFold;
        }
    }
}

}  // namespace cz
