#version 450
// Bounce light on the bounce maps (bounce_surfel.frag): M directions spread uniformly over the
// whole sphere (weight 4/M each: (1/pi) * 4pi/M), the sun's map in layer M. Per unit La (sky)
// and per unit Ld (sun), RGB, everything is irradiance normalised like the sky visibility c.
//
// mode 0 (direct), per surfel texel y: the light it reflects after no bounce,
//     R0 = rho * (c(y), s(y) max(0, n.l)), c(y) = (4/M) sum_{d_i up} V_i f_i max(0, n.d_i)
//     (f_i = dirs[i].dir.w, the sky's shape, src/sky.rs);
//     T_a = R0. With sun_dir.w = 1 only the sun part is recomputed (the loop's refresh).
// mode 1 (iterate), per surfel texel y: T_out = R0 + rho * G[T_in](y): one bounce more.
// mode 2 (gather), per point x (position, normal): out = G[T_in](x).
// mode 4 (gather orders), per point x: the gathers of orders 1..K at once (K = io.x, 2 or 3):
//     order 1 from R0 (= T_0), 2 from T_b (T_1), 3 from T_a (T_2, after two iterations), each
//     written at range.z * (order - 1) + point. The occluder is looked up once a direction for
//     all orders; each order's sum is the same sum mode 2 takes, in the same order.
// mode 5 (surfel starts), per surfel texel y: where its shadow ray to the sun starts, for the
//     CPU's ray cast (photo mode's surfel sun visibility by rays): starts[texel] =
//     (y + n f.w, 1) where the sun is up and n.l > 0, else 0 (no ray: its sun term is 0).
//     Direct mode with io.z = 2 then takes s(y) from sun_bits (bit `texel` of the cast), not
//     from the sun's map.
// mode 3 (probe), per direction i, at points[0] (the object's spot, in free space): what arrives
// from d_i: out = (T_in(texel_i) sky, 1) and (T_in sun, 0) where something blocks d_i (its
// radiance per unit La / Ld is T / pi), zeros where nothing does (the sky, for d_i up).
// G[T](x) = (4/M) sum_i occluded_i(x) * T(texel_i(x)) * max(0, n.d_i): the texel of map i that x
// projects to holds the face x sees in direction d_i when something is there.
// With an inserted object (io.w = M + 1) its maps are layers M+1 .. 2M+1, a second layer per
// direction: of the two occluders the one nearer x is taken, and x is occluded by either.
// Extra skies (EXTRA, a specialisation constant, 0..5; photo mode's --sky auto): EXTRA more sky
// shapes carried beside the sky and the sun, each with its own weights (extra_w), the same
// occluder lookups serving all. A texel's record is then 3 uvec4 (the first as without: sky and
// sun; then the extras' RGB as 15 halves), a gathered point 2 + EXTRA vec4. Each extra's sums
// are formed as the sky's are: its values are the bits a run with that shape as the sky would
// give. A constant, not a push constant: with EXTRA = 0 the compiler drops the extras' code
// (as a uniform branch it doubled the bake's time: lavapipe keeps their arrays in memory).
// range: a dispatch covers part of the work (the real-time loop spreads a refresh over frames):
// texel modes the surfel layers range.x .. range.x + range.y, gather the points range.x ..
// range.x + range.y, written at range.z + k (the half of the gathered buffer being refreshed).
#extension GL_GOOGLE_include_directive : require
#include "common_light.glsl"

layout(local_size_x = 64) in;

layout(set = 0, binding = 0) uniform texture2DArray surfel_albedo;
layout(set = 0, binding = 1) uniform texture2DArray surfel_normal;
layout(set = 0, binding = 2) uniform texture2DArray surfel_depth;
layout(set = 0, binding = 3) uniform sampler nearest;
// A uniform block, not a storage buffer: every lookup reads it, and lavapipe gathers uniform
// loads but loads a storage buffer a lane at a time. 1025: the most directions (1024) and the
// sun (BOUNCE_DIRECTIONS_BYTES in crates/gpu/src/passes/bounce.rs).
layout(std140, set = 0, binding = 4) uniform Directions { Light dirs[1025]; };
layout(std430, set = 0, binding = 5) buffer Direct { uvec4 r0[]; };
layout(std430, set = 0, binding = 6) buffer TransportA { uvec4 ta[]; };
layout(std430, set = 0, binding = 7) buffer TransportB { uvec4 tb[]; };
layout(std430, set = 0, binding = 8) readonly buffer Points { vec4 points[]; };  // position, normal
layout(std430, set = 0, binding = 9) writeonly buffer Gathered { vec4 gathered[]; }; // sky, sun, extras
// The extra skies' weights f_e(d_i): extra e of direction i at extra_w[2i + e / 4][e % 4].
layout(std140, set = 0, binding = 10) uniform ExtraSkies { vec4 extra_w[2050]; };
// The surfels' sun visibility by rays (mode 5 writes the starts, the CPU casts, direct mode
// reads the bits; one texel each, index layer R^2 + texel). A byte-sized stand-in without rays.
layout(std430, set = 0, binding = 11) writeonly buffer SurfelStarts { vec4 starts[]; };
layout(std430, set = 0, binding = 12) readonly buffer SunBits { uint sun_bits[]; };

layout(push_constant) uniform Push {
    vec4 centre_extent; // scene bounding sphere centre, map half extent
    uvec4 params;       // x: mode, y: M, z: R (map side), w: points
    uvec4 io;           // x: input (0 R0, 1 T_a, 2 T_b), y: output (1 T_a, 2 T_b), z: sun up (2: s from sun_bits), w: object's first layer (0: none)
    vec4 f;             // x: 4/M, y: normal offset (world), z: depth bias, w: a shadow ray's start off its surfel (world)
    vec4 sun_dir;       // xyz: unit vector to the sun; w = 1: direct mode keeps R0's sky part (the sun moved)
    uvec4 range;        // x: first layer / point, y: how many, z: gathered output offset (points)
} pc;

#define MAX_EXTRA 5
layout(constant_id = 0) const uint EXTRA = 0u;
// Read through a function, never in a constant expression: glslang would make that an
// OpSpecConstantOp, which naga's SPIR-V reader (the shader tests) does not take. The driver
// folds it all the same.
uint extras() { return EXTRA; }
// Loops over the extras and the orders written out, so that every array index is a constant:
// lavapipe keeps an array indexed by a variable in memory, a lane at a time.
#define FOR_SLOT(BODY) \
    { const uint e = 0u; BODY } { const uint e = 1u; BODY } { const uint e = 2u; BODY } \
    { const uint e = 3u; BODY } { const uint e = 4u; BODY }
#define FOR_EXTRA(BODY) FOR_SLOT(if (e < extras()) { BODY })
#define FOR_ORDER(BODY) { const uint o = 0u; BODY } { const uint o = 1u; BODY } { const uint o = 2u; BODY }
// uvec4s a texel's record takes, vec4s a gathered point takes.
uint record_stride() { return extras() == 0u ? 1u : 3u; }
uint gathered_stride() { return 2u + extras(); }
float extra_weight(uint i, uint e) { return extra_w[2u * i + e / 4u][e % 4u]; }

// Sky (rgb) and sun (rgb) of one texel, as three half-float pairs.
uvec4 pack6(vec3 sky, vec3 sun) {
    return uvec4(packHalf2x16(sky.rg), packHalf2x16(vec2(sky.b, sun.r)), packHalf2x16(sun.gb), 0u);
}
void unpack6(uvec4 v, out vec3 sky, out vec3 sun) {
    vec2 a = unpackHalf2x16(v.x), b = unpackHalf2x16(v.y), c = unpackHalf2x16(v.z);
    sky = vec3(a, b.x);
    sun = vec3(b.y, c);
}
// The extras' RGB (15 halves) in two uvec4.
void pack_extra(vec3 e[MAX_EXTRA], out uvec4 a, out uvec4 b) {
    a = uvec4(packHalf2x16(e[0].rg), packHalf2x16(vec2(e[0].b, e[1].r)), packHalf2x16(e[1].gb), packHalf2x16(e[2].rg));
    b = uvec4(packHalf2x16(vec2(e[2].b, e[3].r)), packHalf2x16(e[3].gb), packHalf2x16(e[4].rg), packHalf2x16(vec2(e[4].b, 0.0)));
}
void unpack_extra(uvec4 a, uvec4 b, out vec3 e[MAX_EXTRA]) {
    vec2 h0 = unpackHalf2x16(a.x), h1 = unpackHalf2x16(a.y), h2 = unpackHalf2x16(a.z), h3 = unpackHalf2x16(a.w);
    vec2 h4 = unpackHalf2x16(b.x), h5 = unpackHalf2x16(b.y), h6 = unpackHalf2x16(b.z), h7 = unpackHalf2x16(b.w);
    e[0] = vec3(h0, h1.x);
    e[1] = vec3(h1.y, h2);
    e[2] = vec3(h3, h4.x);
    e[3] = vec3(h4.y, h5);
    e[4] = vec3(h6, h7.x);
}
uvec4 load(uint which, uint t) {
    if (which == 0u) return r0[t];
    if (which == 1u) return ta[t];
    return tb[t];
}
void store(uint which, uint t, uvec4 v) {
    if (which == 1u) ta[t] = v; else tb[t] = v;
}

// Direction i's occluder of point p (offset along n): the texel index of the face p sees, or
// -1 when nothing lies between p and the map's eye (in the scene's map i, or in the object's
// map io.w + i: the nearer of the two to p).
int occluder(uint i, vec3 p, vec3 n) {
    uint R = pc.params.z;
    vec3 s = light_project(dirs[i].right.xyz, dirs[i].up.xyz, dirs[i].dir.xyz, pc.centre_extent.xyz, pc.centre_extent.w, p + n * pc.f.y);
    vec2 uv = s.xy * 0.5 + 0.5;
    if (any(lessThan(uv, vec2(0.0))) || any(greaterThanEqual(uv, vec2(1.0)))) return -1;
    ivec2 px = ivec2(uv * float(R));
    float z = s.z - pc.f.z;
    float ds = texelFetch(sampler2DArray(surfel_depth, nearest), ivec3(px, int(i)), 0).r;
    uint layer = i;
    bool occ = z > ds;
    if (pc.io.w != 0u) {
        float dobj = texelFetch(sampler2DArray(surfel_depth, nearest), ivec3(px, int(pc.io.w + i)), 0).r;
        // Depth grows away from the eye: the occluder nearer p has the larger depth below z.
        if (z > dobj && (!occ || dobj > ds)) {
            layer = pc.io.w + i;
            occ = true;
        }
    }
    if (!occ) return -1;
    return int((layer * R + uint(px.y)) * R + uint(px.x));
}

// The world position of surfel texel `at` (x, y, layer) of direction `dir`'s map, from its depth.
vec3 surfel_position(ivec3 at, uint dir) {
    float z = texelFetch(sampler2DArray(surfel_depth, nearest), at, 0).r;
    vec2 s = (vec2(at.xy) + 0.5) / float(pc.params.z) * 2.0 - 1.0;
    float r = pc.centre_extent.w;
    return pc.centre_extent.xyz + r * (s.x * dirs[dir].right.xyz + s.y * dirs[dir].up.xyz) + (r - 2.0 * r * z) * dirs[dir].dir.xyz;
}

void gather(uint which, vec3 p, vec3 n, out vec3 sky, out vec3 sun, out vec3 extra[MAX_EXTRA]) {
    sky = vec3(0.0);
    sun = vec3(0.0);
    FOR_EXTRA(extra[e] = vec3(0.0);)
    uint M = pc.params.y, S = record_stride();
    for (uint i = 0u; i < M; ++i) {
        float ndl = dot(n, dirs[i].dir.xyz);
        if (ndl <= 0.0) continue;
        int t = occluder(i, p, n);
        if (t < 0) continue;
        vec3 a, b;
        uint at = uint(t) * S;
        unpack6(load(which, at), a, b);
        sky += a * ndl;
        sun += b * ndl;
        if (extras() > 0u) {
            vec3 x[MAX_EXTRA];
            unpack_extra(load(which, at + 1u), load(which, at + 2u), x);
            FOR_EXTRA(extra[e] += x[e] * ndl;)
        }
    }
    sky *= pc.f.x;
    sun *= pc.f.x;
    FOR_EXTRA(extra[e] *= pc.f.x;)
}

// Mode 4 (gather orders): gather() for each of K transports, one occluder lookup a direction.
// extra[MAX_EXTRA * o + e]: extra sky e of order o + 1.
void gather_orders(uint K, vec3 p, vec3 n, out vec3 sky[3], out vec3 sun[3], out vec3 extra[3 * MAX_EXTRA]) {
    const uint src[3] = uint[3](0u, 2u, 1u);
    for (uint o = 0u; o < 3u; ++o) { sky[o] = vec3(0.0); sun[o] = vec3(0.0); }
    FOR_ORDER(FOR_EXTRA(extra[MAX_EXTRA * o + e] = vec3(0.0);))
    uint M = pc.params.y, S = record_stride();
    for (uint i = 0u; i < M; ++i) {
        float ndl = dot(n, dirs[i].dir.xyz);
        if (ndl <= 0.0) continue;
        int t = occluder(i, p, n);
        if (t < 0) continue;
        uint at = uint(t) * S;
        for (uint o = 0u; o < K; ++o) {
            vec3 a, b;
            unpack6(load(src[o], at), a, b);
            sky[o] += a * ndl;
            sun[o] += b * ndl;
        }
        if (extras() > 0u) {
            FOR_ORDER(if (o < K) {
                vec3 x[MAX_EXTRA];
                unpack_extra(load(src[o], at + 1u), load(src[o], at + 2u), x);
                FOR_EXTRA(extra[MAX_EXTRA * o + e] += x[e] * ndl;)
            })
        }
    }
    for (uint o = 0u; o < 3u; ++o) { sky[o] *= pc.f.x; sun[o] *= pc.f.x; }
    FOR_ORDER(FOR_EXTRA(extra[MAX_EXTRA * o + e] *= pc.f.x;))
}

void main() {
    uint mode = pc.params.x, M = pc.params.y, R = pc.params.z;
    if (mode == 4u) {
        uint j = gl_GlobalInvocationID.y * gl_NumWorkGroups.x * 64u + gl_GlobalInvocationID.x;
        if (j >= pc.range.y) return;
        uint k = pc.range.x + j;
        if (k >= pc.params.w) return;
        vec4 pn = points[2u * k + 1u];
        vec3 sky[3], sun[3], extra[3 * MAX_EXTRA];
        uint K = min(pc.io.x, 3u);
        if (pn.w > 0.5) {
            gather_orders(K, points[2u * k].xyz, pn.xyz, sky, sun, extra);
        } else {
            for (uint o = 0u; o < 3u; ++o) { sky[o] = vec3(0.0); sun[o] = vec3(0.0); }
            FOR_ORDER(FOR_EXTRA(extra[MAX_EXTRA * o + e] = vec3(0.0);))
        }
        uint G = gathered_stride();
        for (uint o = 0u; o < K; ++o) {
            uint at = pc.range.z * o + k;
            gathered[G * at] = vec4(sky[o], 0.0);
            gathered[G * at + 1u] = vec4(sun[o], 0.0);
        }
        FOR_ORDER(if (o < K) { FOR_EXTRA(gathered[G * (pc.range.z * o + k) + 2u + e] = vec4(extra[MAX_EXTRA * o + e], 0.0);) })
        return;
    }
    if (mode == 3u) {
        uint i = gl_GlobalInvocationID.x;
        if (i >= M) return;
        int t = occluder(i, points[0].xyz, vec3(0.0));
        vec3 sky = vec3(0.0), sun = vec3(0.0);
        // (Extras are photo mode's: a probe reads the sky and the sun alone.)
        if (t >= 0) unpack6(load(pc.io.x, uint(t) * record_stride()), sky, sun);
        gathered[2u * i] = vec4(sky, t >= 0 ? 1.0 : 0.0);
        gathered[2u * i + 1u] = vec4(sun, 0.0);
        return;
    }
    if (mode == 2u) {
        uint j = gl_GlobalInvocationID.y * gl_NumWorkGroups.x * 64u + gl_GlobalInvocationID.x;
        if (j >= pc.range.y) return;
        uint k = pc.range.x + j;
        if (k >= pc.params.w) return;
        vec4 pn = points[2u * k + 1u];
        vec3 sky = vec3(0.0), sun = vec3(0.0), extra[MAX_EXTRA];
        FOR_EXTRA(extra[e] = vec3(0.0);)
        if (pn.w > 0.5) gather(pc.io.x, points[2u * k].xyz, pn.xyz, sky, sun, extra);
        uint o = pc.range.z + k, G = gathered_stride();
        gathered[G * o] = vec4(sky, 0.0);
        gathered[G * o + 1u] = vec4(sun, 0.0);
        FOR_EXTRA(gathered[G * o + 2u + e] = vec4(extra[e], 0.0);)
        return;
    }
    // Surfel texel: x over the layer's texels, y the layer (the sun's layers hold no surfels).
    uint within = gl_GlobalInvocationID.x, layer = pc.range.x + gl_GlobalInvocationID.y;
    uint obj = pc.io.w;
    uint layers = obj != 0u ? 2u * (M + 1u) : M;
    if (within >= R * R || gl_GlobalInvocationID.y >= pc.range.y || layer >= layers || layer == M || (obj != 0u && layer == obj + M)) return;
    uint dir = (obj != 0u && layer >= obj) ? layer - obj : layer;
    uint S = record_stride();
    uint texel = layer * R * R + within;
    uint t = texel * S; // the texel's first uvec4
    ivec3 at = ivec3(int(within % R), int(within / R), int(layer));
    vec4 nrm = texelFetch(sampler2DArray(surfel_normal, nearest), at, 0);
    if (mode == 5u) {
        vec4 start = vec4(0.0);
        if (nrm.w >= 0.5 && pc.io.z != 0u && dot(nrm.xyz, pc.sun_dir.xyz) > 0.0) {
            start = vec4(surfel_position(at, dir) + nrm.xyz * pc.f.w, 1.0);
        }
        starts[texel] = start;
        return;
    }
    if (nrm.w < 0.5) {
        for (uint q = 0u; q < S; ++q) {
            if (mode == 0u) { r0[t + q] = uvec4(0u); ta[t + q] = uvec4(0u); } else store(pc.io.y, t + q, uvec4(0u));
        }
        return;
    }
    vec3 n = nrm.xyz;
    vec3 rho = texelFetch(sampler2DArray(surfel_albedo, nearest), at, 0).rgb;
    vec3 p = surfel_position(at, dir);
    if (mode == 0u) {
        float sunterm = 0.0;
        float ndl = dot(n, pc.sun_dir.xyz);
        bool lit = pc.io.z == 2u ? ((sun_bits[texel / 32u] >> (texel % 32u)) & 1u) != 0u : occluder(M, p, n) < 0;
        if (pc.io.z != 0u && ndl > 0.0 && lit) sunterm = ndl;
        vec3 sky_r0;
        if (pc.sun_dir.w > 0.5) {
            // The sun moved, the geometry did not: the sky part of R0 stands (one lookup, not M;
            // the extras' records too, as they are).
            vec3 sun_old;
            unpack6(r0[t], sky_r0, sun_old);
            for (uint q = 1u; q < S; ++q) ta[t + q] = r0[t + q];
        } else {
            float c = 0.0;
            float ce[MAX_EXTRA] = float[MAX_EXTRA](0.0, 0.0, 0.0, 0.0, 0.0);
            for (uint i = 0u; i < M; ++i) {
                float ndl_i = dot(n, dirs[i].dir.xyz);
                if (ndl_i <= 0.0 || dirs[i].dir.y <= 0.0) continue;
                if (occluder(i, p, n) < 0) {
                    c += ndl_i * dirs[i].dir.w;
                    FOR_EXTRA(ce[e] += ndl_i * extra_weight(i, e);)
                }
            }
            sky_r0 = rho * (c * pc.f.x);
            if (extras() > 0u) {
                vec3 x[MAX_EXTRA];
                FOR_SLOT(x[e] = e < extras() ? rho * (ce[e] * pc.f.x) : vec3(0.0);)
                uvec4 a, b;
                pack_extra(x, a, b);
                r0[t + 1u] = a;
                ta[t + 1u] = a;
                r0[t + 2u] = b;
                ta[t + 2u] = b;
            }
        }
        uvec4 v = pack6(sky_r0, rho * sunterm);
        r0[t] = v;
        ta[t] = v;
        return;
    }
    vec3 sky, sun, sky0, sun0, extra[MAX_EXTRA];
    gather(pc.io.x, p, n, sky, sun, extra);
    unpack6(r0[t], sky0, sun0);
    store(pc.io.y, t, pack6(sky0 + rho * sky, sun0 + rho * sun));
    if (extras() > 0u) {
        vec3 x0[MAX_EXTRA], x[MAX_EXTRA];
        unpack_extra(r0[t + 1u], r0[t + 2u], x0);
        FOR_SLOT(x[e] = e < extras() ? x0[e] + rho * extra[e] : vec3(0.0);)
        uvec4 a, b;
        pack_extra(x, a, b);
        store(pc.io.y, t + 1u, a);
        store(pc.io.y, t + 2u, b);
    }
}
