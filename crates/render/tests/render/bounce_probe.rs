//! The engine light with bounce light (issue 17): a light probe at the object's spot, projected
//! on second-order SH, gives an engine the irradiance the sky and the twin's bounce light give a
//! surface there, for any normal: the probe's own sum within what nine coefficients hold, and
//! the bounce gather's light at that point facing up and down.

use glam::Vec3;
use sunsky_model::engine_light::EngineLight;
use sunsky_render::renderer::{BounceConfig, BounceRenderer};
use sunsky_testkit::*;

#[test]
fn the_probe_sh_gives_the_gathered_bounce_light_and_the_sky_for_any_normal() {
    let core = core();
    let scene = shipped("wall_holes");
    let cfg = BounceConfig { directions: 64, res: 128, bounces: 2, ..Default::default() };
    let spot = scene.object_spot().position;
    let normals = [Vec3::Y, -Vec3::Y, Vec3::X, -Vec3::X, Vec3::Z, -Vec3::Z, Vec3::new(1.0, -1.0, 0.5).normalize()];
    let mut r = BounceRenderer::new(core.clone(), scene.clone(), cfg, 64, None).unwrap();
    let probe = r.probe(scene.sun_direction, spot).unwrap();
    assert_eq!(probe.len(), 64);
    let points: Vec<([f32; 3], [f32; 3])> = normals.iter().map(|n| (spot.into(), (*n).into())).collect();
    let gathered = r.gather(scene.sun_direction, &points).unwrap();
    let (la, ld) = (scene.light.la, scene.light.ld);
    let e = EngineLight::with_probe(la, ld, scene.sun_direction, Vec3::Y, &probe, scene.sky, scene.sun_direction);
    // The sky the probe sees (its open upper directions), with the gather's weights.
    let w = 4.0 / probe.len() as f32;
    let up_irradiance =
        la[1] * w * probe.iter().filter(|p| !p.blocked && p.direction.y > 0.0).map(|p| p.direction.y).sum::<f32>();
    for (n, g) in normals.iter().zip(&gathered) {
        let c = w * probe
            .iter()
            .filter(|p| !p.blocked && p.direction.y > 0.0)
            .map(|p| n.dot(p.direction).max(0.0))
            .sum::<f32>();
        let want: [f32; 3] = std::array::from_fn(|k| la[k] * (c + g.sky[k]) + ld[k] * g.sun[k]);
        let got = e.sh_irradiance(*n);
        // The probe's own irradiance, before the SH: its blocked directions' light is what the
        // gather sums (the gather looks from 1.5 texels off the point, along n).
        let direct: [f32; 3] = std::array::from_fn(|k| {
            w * probe
                .iter()
                .map(|p| {
                    let cos = n.dot(p.direction).max(0.0);
                    if p.blocked {
                        (la[k] * p.sky[k] + ld[k] * p.sun[k]) * cos
                    } else if p.direction.y > 0.0 {
                        la[k] * cos
                    } else {
                        0.0
                    }
                })
                .sum::<f32>()
        });
        eprintln!("n {n:?}: SH {got:?}, probe {direct:?}, sky + gathered bounce light {want:?}");
        for k in 0..3 {
            let (d, g) = (direct[k], want[k]);
            // Nine coefficients hold this environment's irradiance well (they hold any within
            // about 9 % of its scale, Ramamoorthi and Hanrahan 2001): 3 % of the irradiance up.
            assert!((got[k] - d).abs() <= 0.03 * up_irradiance, "n {n:?}, channel {k}: SH {} vs probe {d}", got[k]);
            // Up and down the probe's light is the gather's (sideways the gather, which looks
            // from 1.5 texels, 17 cm, off the point along n, sees other texels of the wall's holes).
            if n.y.abs() > 0.99 {
                assert!((d - g).abs() <= 0.03 * up_irradiance, "n {n:?}, channel {k}: probe {d} vs gathered {g}");
            }
        }
    }
    // Facing down, the ground's bounce light is all there is, and the SH carries it (the
    // open-sky SH gives none).
    let down = e.sh_irradiance(-Vec3::Y)[1];
    let down_gather = la[1] * gathered[1].sky[1] + ld[1] * gathered[1].sun[1];
    assert!(down_gather > 0.02 * up_irradiance, "the ground reflects light up: {down_gather}");
    assert!((down - down_gather).abs() <= 0.15 * down_gather, "facing down: SH {down} vs gathered {down_gather}");
    let open = EngineLight::new(la, ld, scene.sun_direction, Vec3::Y).sh_irradiance(-Vec3::Y)[1];
    assert!(open.abs() < 1e-4);
    drop(r);
    assert_clean(&core);
}

#[test]
fn bounce_maps_too_large_for_one_storage_binding_are_refused_by_name() {
    // 1024 directions at 512 x 512 texels: 4 GiB a transport buffer, past any device's
    // maxStorageBufferRange (lavapipe's 128 MiB): an error naming the flags, not a validation
    // error or a crash.
    let core = core();
    let scene = shipped("wall_holes");
    let cfg = BounceConfig { directions: 1024, res: 512, bounces: 1, ..Default::default() };
    let err = BounceRenderer::new(core.clone(), scene, cfg, 16, None).err().expect("refused");
    let msg = err.to_string();
    assert!(msg.contains("--bounce-directions") && msg.contains("binds at most"), "{msg}");
    assert_clean(&core);
}
