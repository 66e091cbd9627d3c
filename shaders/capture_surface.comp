#version 450
// Real-time capture, static half: what the estimator needs of the digital view that does not
// change while the scene and camera are static, packed once per loop (not per frame) into a
// mapped buffer. Per pixel two vec4s:
//   surface[2i]     = (rho.r, rho.g, rho.b, c)
//   surface[2i + 1] = (n.x, n.y, n.z, 0)        n unit
// c = -1 marks a pixel without geometry (background). The per-frame half (camera-view radiance
// and sun shadow s) is copied image-to-buffer per capture. Read by estimator::estimate_packed.
layout(local_size_x = 8, local_size_y = 8) in;

layout(set = 0, binding = 0) uniform texture2D albedo_img;
layout(set = 0, binding = 1) uniform texture2D normal_img;
layout(set = 0, binding = 2) uniform texture2D sky_visibility_img;
layout(std430, set = 0, binding = 3) writeonly buffer Surface { vec4 surface[]; };
layout(set = 0, binding = 4) uniform sampler nearest;

layout(push_constant) uniform Push {
    uvec4 size;     // x: width, y: height
} pc;

#define FETCH(img, px) texelFetch(sampler2D(img, nearest), px, 0)

void main() {
    uvec2 g = gl_GlobalInvocationID.xy;
    if (g.x >= pc.size.x || g.y >= pc.size.y) return;
    ivec2 px = ivec2(g);
    uint i = 2u * (g.y * pc.size.x + g.x);
    vec4 nrm = FETCH(normal_img, px);
    if (nrm.w < 0.5) {
        surface[i] = vec4(0.0, 0.0, 0.0, -1.0);
        surface[i + 1u] = vec4(0.0);
        return;
    }
    float c = clamp(FETCH(sky_visibility_img, px).r, 0.0, 1.0);
    surface[i] = vec4(FETCH(albedo_img, px).rgb, c);
    surface[i + 1u] = vec4(normalize(nrm.xyz), 0.0);
}
