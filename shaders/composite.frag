#version 450
// Real-time composite of the inserted object into the camera view with the newest estimate
// (La, Ld): the same rule as insert::composite on the CPU.
//   object pixels: rho/pi (La c_after + Ld s_after max(0, n.l))
//   scene pixels:  camera radiance * E_after / E_before, E = La c + Ld s max(0, n.l)
//                  (where E_before ~ 0: add rho/pi (E_after - E_before))
// c comes from the insertion's cached visibilities (static geometry), s from this frame's sun.
layout(set = 0, binding = 0) uniform texture2D radiance_img;   // camera view, before insertion
layout(set = 0, binding = 1) uniform texture2D albedo_img;     // after view (w = 2: object)
layout(set = 0, binding = 2) uniform texture2D normal_img;     // after view (w = 0: background)
layout(set = 0, binding = 3) uniform texture2D sky_vis_img;    // zw: c_before, c_after (cached)
layout(set = 0, binding = 4) uniform texture2D sun_vis_img;    // xy: s_before, s_after (this frame)
layout(set = 0, binding = 5) uniform sampler nearest;

layout(push_constant) uniform Push {
    vec4 la;      // estimated sky irradiance (rgb); w: 1 when an estimate exists
    vec4 ld;      // estimated sun irradiance (rgb)
    vec4 sun_dir; // unit vector to the sun; w: epsilon below which E_before counts as zero
} pc;

layout(location = 0) out vec4 out_frame;

const float INV_PI = 0.31830988618379067;
#define FETCH(img, px) texelFetch(sampler2D(img, nearest), px, 0)

void main() {
    ivec2 px = ivec2(gl_FragCoord.xy);
    vec3 before = FETCH(radiance_img, px).rgb;
    vec4 nrm = FETCH(normal_img, px);
    if (pc.la.w < 0.5 || nrm.w < 0.5) { out_frame = vec4(before, 1.0); return; }
    vec4 alb = FETCH(albedo_img, px);
    vec2 c = FETCH(sky_vis_img, px).zw;
    vec2 s = FETCH(sun_vis_img, px).xy;
    float ndl = max(0.0, dot(nrm.xyz, pc.sun_dir.xyz));
    vec3 ea = pc.la.rgb * c.y + pc.ld.rgb * s.y * ndl;
    if (alb.w > 1.5) { out_frame = vec4(alb.rgb * INV_PI * ea, 1.0); return; }
    vec3 eb = pc.la.rgb * c.x + pc.ld.rgb * s.x * ndl;
    vec3 ratio = before * ea / max(eb, vec3(1e-30));
    vec3 added = max(before + alb.rgb * INV_PI * (ea - eb), vec3(0.0));
    out_frame = vec4(mix(added, ratio, greaterThan(eb, vec3(pc.sun_dir.w))), 1.0);
}
