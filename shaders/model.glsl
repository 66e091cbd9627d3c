// The lighting model on the GPU: the twin of src/model.rs (keep the two in step; a test renders
// the loop's composite and compares it with the CPU's: bit for bit on lavapipe).
//   L = rho/pi * (La * c + Ld * s * max(0, n.l))
const float INV_PI = 0.31830988618379067;

// The sun term s * max(0, n.l), for a unit normal n and unit l towards the sun.
float sun_term(float s, vec3 n, vec3 l) {
    return s * max(0.0, dot(n, l));
}

// Irradiance E = La * c + Ld * sun.
vec3 irradiance(vec3 la, vec3 ld, float c, float sun) {
    return la * c + ld * sun;
}

// The radiance of the sky itself (a background pixel): La/pi.
vec3 sky_radiance(vec3 la) {
    return la * INV_PI;
}

// Radiance rho/pi * E of a diffuse point.
vec3 model_radiance(vec3 rho, vec3 la, vec3 ld, float c, float sun) {
    return rho * INV_PI * irradiance(la, ld, c, sun);
}

// A scene pixel after the insertion: before * E_after / E_before; where E_before <= eps the
// ratio is undefined and the change is added, max(0, before + rho/pi (E_after - E_before)).
// Where the object changes nothing (E_after == E_before) the pixel is `before`, bit for bit.
vec3 composite_scene(vec3 before, vec3 rho, vec3 eb, vec3 ea, float eps) {
    vec3 ratio = before * (ea / max(eb, vec3(1e-30)));
    vec3 added = max(before + rho * INV_PI * (ea - eb), vec3(0.0));
    vec3 changed = mix(added, ratio, greaterThan(eb, vec3(eps)));
    return mix(changed, before, equal(ea, eb));
}
