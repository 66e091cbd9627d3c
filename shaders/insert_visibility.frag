#version 450
// Object insertion: visibilities of the digital view *with* the object, from the scene's cached
// shadow maps (sun map; hemisphere array, layer j = light j + 1) combined with maps of the
// object alone, V = V_scene * V_object, so moving the object re-renders only its own maps.
// Outputs, per pixel of the after-view G-buffer:
//   vis0 = (s_before, s_after, c_before, c_after)   model visibilities (cosine-weighted c, each
//                                                    light weighted by the sky's shape, dir.w)
//   vis1 = (c'_before, c'_after, 0, 0)               thesis-style sky term: (1/N) sum V_i, no cosine
#extension GL_GOOGLE_include_directive : require
#include "common_light.glsl"

layout(set = 0, binding = 0) uniform texture2D albedo_img;
layout(set = 0, binding = 1) uniform texture2D normal_img;
layout(set = 0, binding = 2) uniform texture2D position_img;
layout(set = 0, binding = 3) uniform texture2DArray scene_maps;
layout(set = 0, binding = 4) uniform texture2DArray object_maps;
layout(std430, set = 0, binding = 5) readonly buffer Lights { Light lights[]; };
layout(set = 0, binding = 6) uniform sampler nearest;
layout(set = 0, binding = 7) uniform samplerShadow compare;
layout(set = 0, binding = 8) uniform texture2D scene_sun;
layout(set = 0, binding = 9) uniform texture2D object_sun;
// The hemisphere lights' records from pc.batch.z on (a dynamic offset into `lights`): the loop
// reads these (lavapipe gathers uniform loads, but loads a storage buffer a lane at a time).
layout(std140, set = 0, binding = 10) uniform LightWindow { Light window[1024]; };

layout(push_constant) uniform Push {
    vec4 centre_extent; // scene (and object) bounding sphere centre, shadow half extent
    vec4 shadow;        // hemisphere maps: y normal offset (world), z depth bias; w: 1 in the draw
                        // that writes the sun's terms (the first; the draws add up by blending)
    uvec4 batch;        // x: this draw's first light (records 1..N = array layers 0..N-1), y: its
                        // lights, z: the window's first record, w: the sun's light record (frames
                        // in flight each have their own)
    vec4 weight;        // x: 2/N; y, z: the sun map's normal offset and depth bias; w: N
} pc;

layout(location = 0) out vec4 out_vis0;
layout(location = 1) out vec4 out_vis1;

vec3 coords(vec3 right, vec3 up, vec3 dir, vec3 p, vec3 n, float offset, float bias) {
    vec3 s = light_project(right, up, dir, pc.centre_extent.xyz, pc.centre_extent.w, p + n * offset);
    return vec3(s.xy * 0.5 + 0.5, s.z - bias);
}

// (V_scene, V_scene * V_object) of hemisphere light li (array layer li - 1), window record w.
vec2 visibility(uint li, uint w, vec3 p, vec3 n) {
    vec3 c = coords(window[w].right.xyz, window[w].up.xyz, window[w].dir.xyz, p, n, pc.shadow.y, pc.shadow.z);
    vec4 t = vec4(c.xy, float(li - 1u), c.z);
    float vs = texture(sampler2DArrayShadow(scene_maps, compare), t);
    float vo = texture(sampler2DArrayShadow(object_maps, compare), t);
    return vec2(vs, vs * vo);
}

void main() {
    ivec2 px = ivec2(gl_FragCoord.xy);
    vec4 nrm = texelFetch(sampler2D(normal_img, nearest), px, 0);
    if (nrm.w < 0.5) { out_vis0 = vec4(0.0); out_vis1 = vec4(0.0); return; }
    vec3 n = nrm.xyz;
    vec3 p = texelFetch(sampler2D(position_img, nearest), px, 0).xyz;
    vec2 sun = vec2(0.0);
    if (pc.shadow.w > 0.5) {
        uint si = pc.batch.w;
        vec3 sc = coords(lights[si].right.xyz, lights[si].up.xyz, lights[si].dir.xyz, p, n, pc.weight.y, pc.weight.z);
        float sun_s = texture(sampler2DShadow(scene_sun, compare), sc);
        float sun_o = texture(sampler2DShadow(object_sun, compare), sc);
        sun = vec2(sun_s, sun_s * sun_o);
    }
    vec2 c = vec2(0.0);
    vec2 c_flat = vec2(0.0);
    uint w0 = pc.batch.x - pc.batch.z;
    for (uint i = 0u; i < pc.batch.y; ++i) {
        uint w = w0 + i;
        float ndl = dot(n, window[w].dir.xyz);
        if (ndl <= 0.0) continue;
        vec2 v = visibility(pc.batch.x + i, w, p, n);
        c += v * (ndl * window[w].dir.w);
        c_flat += v;
    }
    float k = pc.weight.x;
    out_vis0 = vec4(sun.x, sun.y, c.x * k, c.y * k);
    out_vis1 = vec4(c_flat / max(pc.weight.w, 1.0), 0.0, 0.0);
}
