//! `--sky auto`'s candidates sharing their passes: one bounce bake carrying several skies, and
//! one sky-visibility pass weighing every candidate's shapes, each giving the bits its own
//! render gives.

use sunsky_model::sky::SkyModel;
use sunsky_render::renderer::{BounceConfig, BounceRenderer, FrameParams, Renderer};
use sunsky_testkit::*;

fn bits3(v: &[[f32; 3]]) -> Vec<u32> {
    v.iter().flatten().map(|x| x.to_bits()).collect()
}

#[test]
fn a_bake_carrying_extra_skies_gives_each_sky_the_bits_of_its_own_bake() {
    let core = core();
    let scene = shipped("bricks");
    let points = view_points(&core, &scene, 40, 30);
    let extra: Vec<SkyModel> = [2.0, 4.5, 9.0].map(|t| SkyModel::HosekWilkie { turbidity: t }).to_vec();
    // Fused gathers (K = 2, 3), order by order (K = 1, and `each`).
    for (bounces, each) in [(1, false), (2, false), (3, false), (2, true)] {
        let cfg = BounceConfig { directions: 16, res: 32, bounces, ..Default::default() };
        let mut shared =
            BounceRenderer::with_skies(core.clone(), scene.clone(), cfg, points.len(), None, &extra).unwrap();
        let got = shared.gather_orders_skies(scene.sun_direction, &points, each).unwrap();
        drop(shared);
        let alone = |sky: SkyModel| {
            let s = sunsky_io::scene::Scene { sky, ..scene.clone() };
            let mut b = BounceRenderer::new(core.clone(), s, cfg, points.len(), None).unwrap();
            b.gather_orders(scene.sun_direction, &points).unwrap()
        };
        let base = alone(scene.sky);
        assert_eq!(got.orders.len(), bounces as usize);
        assert_eq!(got.extra.len(), extra.len());
        for (k, o) in base.iter().enumerate() {
            let (sky, sun): (Vec<_>, Vec<_>) = o.iter().map(|t| (t.sky, t.sun)).unzip();
            let (gsky, gsun): (Vec<_>, Vec<_>) = got.orders[k].iter().map(|t| (t.sky, t.sun)).unzip();
            assert!(bits3(&sky) == bits3(&gsky), "K {bounces} order {}: the scene's sky differs", k + 1);
            assert!(bits3(&sun) == bits3(&gsun), "K {bounces} order {}: the sun differs", k + 1);
        }
        for (e, m) in extra.iter().enumerate() {
            let own = alone(*m);
            for (k, o) in own.iter().enumerate() {
                let sky: Vec<[f32; 3]> = o.iter().map(|t| t.sky).collect();
                assert!(bits3(&sky) == bits3(&got.extra[e][k]), "K {bounces} order {}: {m} differs", k + 1);
                let base_sky: Vec<[f32; 3]> = base[k].iter().map(|t| t.sky).collect();
                assert!(bits3(&sky) != bits3(&base_sky), "{m}'s sky is not the uniform sky's");
            }
        }
    }
    assert_clean(&core);
}

#[test]
fn the_candidates_pass_gives_each_sky_the_bits_of_its_own_frame() {
    let core = core();
    let scene = shipped("bricks");
    let models: Vec<SkyModel> =
        std::iter::once(SkyModel::Uniform).chain([2.0, 6.5].map(|t| SkyModel::HosekWilkie { turbidity: t })).collect();
    // Three batches of 8 lights (the lanes add batch by batch, as c does), and one of all.
    for (lights, batch_layers) in [(24, 8), (16, 32)] {
        let base = sunsky_render::renderer::RenderConfig { batch_layers, ..config(40, 30, 256, 256) };
        let mut p = FrameParams::from_scene(&scene, lights);
        p.lights = lights;
        p.camera_view = false;
        let cfg = sunsky_render::renderer::RenderConfig { sky_candidates: models.clone(), ..base.clone() };
        let mut r = Renderer::new(core.clone(), scene.clone(), cfg).unwrap();
        render(&mut r, &p);
        let lanes = r.read_sky_candidates().expect("a renderer with candidates");
        drop(r);
        assert_eq!(lanes.len(), models.len());
        for (m, got) in models.iter().zip(&lanes) {
            let shaped = *m != SkyModel::Uniform;
            let cfg = sunsky_render::renderer::RenderConfig { three_channel_sky: shaped, ..base.clone() };
            let mut r = Renderer::new(core.clone(), scene.clone(), cfg).unwrap();
            let mut q = p.clone();
            q.sky = *m;
            if shaped {
                q.sky_channel = sunsky_model::sky::ShapeChannel::GreenRedBlue;
            }
            let (c, _) = render(&mut r, &q);
            let mut own = vec![c.sky_visibility];
            if shaped {
                own.extend(r.read_sky_red_blue().unwrap());
            }
            assert_eq!(got.len(), own.len(), "{m}: lanes");
            for (k, (g, o)) in got.iter().zip(&own).enumerate() {
                let (g, o): (Vec<u32>, Vec<u32>) =
                    (g.iter().map(|x| x.to_bits()).collect(), o.iter().map(|x| x.to_bits()).collect());
                assert!(g == o, "{lights} lights, batches of {batch_layers}: {m} lane {k} differs from its own frame");
            }
            assert!(own[0].iter().any(|&x| x > 0.0), "some sky seen");
        }
        assert!(lanes[1][0] != lanes[0][0], "a shaped sky's c is not the uniform sky's");
    }
    assert_clean(&core);
}

/// `--sky auto` on a photo rendered under a clear sky, with bounce light (orders 1..3), a
/// footprint and the cache: the shared candidates give every candidate's held-out residual,
/// the choice and the chosen view of the candidates rendered one by one, bit for bit; a second
/// run reads every candidate from the cache and gives them again.
#[test]
fn auto_sky_with_shared_candidates_is_auto_sky_with_each_rendered_alone() {
    use sunsky_render::photo::sky_choice::choose_sky;
    use sunsky_render::photo::{BakeCache, BounceSettings};
    let core = core();
    let base = shipped("wall_holes");
    let truth = SkyModel::HosekWilkie { turbidity: 4.5 };
    let scene = sunsky_io::scene::Scene { sky: truth, ..base.clone() };
    let (w, h) = (48, 36);
    let mut r = Renderer::new(core.clone(), scene.clone(), config(w, h, 256, 256)).unwrap();
    let mut p = FrameParams::from_scene(&scene, 32);
    p.lights = 32;
    let (cap, _) = render(&mut r, &p);
    drop(r);
    let bounce = BounceSettings { directions: 16, res: 32, coarse_check: false, ..Default::default() };
    let opts = sunsky_model::estimator::EstimateOptions::default();
    let choose = |cfg: &sunsky_render::renderer::RenderConfig| {
        choose_sky(&core, &base, cfg, 16, 2, bounce, &cap.radiance, None, &opts, &mut |_| {}).expect("the choice runs")
    };
    let each = choose(&sunsky_render::renderer::RenderConfig { sky_candidates_each: true, ..config(w, h, 256, 256) });
    let dir = tempfile::tempdir().unwrap();
    let cache = BakeCache::new(dir.path());
    let cached = sunsky_render::renderer::RenderConfig { bakes: Some(cache.clone()), ..config(w, h, 256, 256) };
    let shared = choose(&cached);
    let n = 1 + sunsky_model::sky::AUTO_TURBIDITIES.len();
    let outcomes = |from: usize| -> Vec<&'static str> { cache.events_since(from).iter().map(|e| e.outcome).collect() };
    assert_eq!(outcomes(0), vec!["miss"; 2 * n], "every candidate's view and sun rendered and kept");
    let warm = choose(&cached);
    assert_eq!(outcomes(2 * n), vec!["hit"; 2 * n], "every candidate's view and sun read back");
    let held = |c: &sunsky_render::photo::sky_choice::ChosenSky| -> Vec<(String, Option<u64>, usize)> {
        c.report.candidates.iter().map(|k| (k.model.clone(), k.held_out_rss.map(f64::to_bits), k.bounces)).collect()
    };
    let view = |c: &sunsky_render::photo::sky_choice::ChosenSky| -> Vec<u32> {
        let v = &c.view;
        let mut b: Vec<u32> = v.sky_visibility.iter().chain(&v.sun_shadow).map(|x| x.to_bits()).collect();
        let t = v.terms.as_ref().expect("footprint terms");
        b.extend(t.sky.iter().chain(&t.sun).flatten().map(|x| x.to_bits()));
        b.extend(c.orders.iter().flat_map(|o| o.sky.iter().chain(&o.sun)).flatten().map(|x| x.to_bits()));
        b
    };
    eprintln!("chose {} ({})", each.model, each.report.reason);
    assert_eq!(held(&shared), held(&each), "the candidates' held-out residuals");
    assert_eq!(shared.model, each.model);
    assert!(view(&shared) == view(&each), "the chosen view");
    assert_eq!(held(&warm), held(&each), "from the cache");
    assert!(view(&warm) == view(&each), "the chosen view from the cache");
    assert_eq!(each.report.candidates.len(), 1 + sunsky_model::sky::AUTO_TURBIDITIES.len());
    assert!(each.report.candidates.iter().any(|c| c.bounces > 0), "bounce light in the fits");
    assert_clean(&core);
}
