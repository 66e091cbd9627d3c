// The lighting model on the GPU: the twin of crates/model/src/model.rs (keep the two in step;
// tests render the loop's composite, with and without bounce light and under a shaped sky, and
// compare it with the CPU's: bit for bit on lavapipe).
//   L_k = rho_k/pi * (La_k * (c + t_sky_k) + Ld_k * (s * max(0, n.l) + t_sun_k))
// t: a point's column terms (bounce light b_sky, b_sun; a shaped sky's channels; a footprint's
// share), zero in the base model L = rho/pi * (La * c + Ld * s * max(0, n.l)).
const float INV_PI = 0.31830988618379067;

// The model's two columns at a point, per channel, before rho/pi (model.rs `Columns`).
struct Columns {
    vec3 sky;
    vec3 sun;
};

// c and the sun term with the point's column terms added per channel (`Columns::with_terms`).
Columns columns_with_terms(float c, float sun, vec3 t_sky, vec3 t_sun) {
    return Columns(c + t_sky, sun + t_sun);
}

// The base model's columns: c and the sun term in every channel (`Columns::direct`).
Columns columns_direct(float c, float sun) {
    return Columns(vec3(c), vec3(sun));
}

// The sun term s * max(0, n.l), for a unit normal n and unit l towards the sun.
float sun_term(float s, vec3 n, vec3 l) {
    return s * max(0.0, dot(n, l));
}

// Irradiance E_k = La_k sky_k + Ld_k sun_k.
vec3 irradiance(vec3 la, vec3 ld, Columns col) {
    return la * col.sky + ld * col.sun;
}

// The radiance of the sky itself (a background pixel): La/pi.
vec3 sky_radiance(vec3 la) {
    return la * INV_PI;
}

// Radiance rho/pi * E of a diffuse point.
vec3 model_radiance(vec3 rho, vec3 la, vec3 ld, Columns col) {
    return rho * INV_PI * irradiance(la, ld, col);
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
