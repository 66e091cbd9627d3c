//! Barriers derived from use. Each pass of every submission declares what it reads and writes:
//! the resources its descriptor set binds (`PassObjects::reads`: sampled images, storage and
//! uniform buffers, read in the set's shader stages, or the reads a compute step names), its
//! attachments, copy destinations and the storage buffers a compute pass writes. Before a
//! pass, `Tracker::pass` records the one global memory barrier the pass's hazards need, or none:
//! - read or write after a write not yet made visible to that use: an execution and memory
//!   dependency from the write's stage and access to the use's;
//! - write after reads: an execution dependency from the reading stages.
//!
//! Images stay in GENERAL layout (set-up moves every target there once), so a global memory
//! barrier is all a hazard needs; lavapipe runs passes in order whatever the barrier says, but
//! a GPU overlaps the passes that do not depend on each other (the three sun maps, the four `s`
//! passes). The synchronization validation layer, on in every test, checks the result.
//!
//! A tracker's state lives across submissions (one queue: submission order orders them). Each
//! renderer's context has one for everything it records (`renderer::RenderContext::sync`), the
//! loop's frames one of their own; where work one tracker did not see may have run (the other
//! tracker's, a bounce refresh's steps, uploads), `forget` or `untracked` makes the next
//! barrier a full one.
//!
//! It holds no Vulkan objects. Its table is reserved at creation and never grows past it on
//! the frame path: the tracker allocates nothing per frame.

use crate::vk::VulkanCore;
use ash::vk;

/// A resource a pass uses: a pool image or buffer, by handle.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Resource {
    Image(vk::Image),
    Buffer(vk::Buffer),
}

/// How a pass uses a resource.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Use {
    /// A colour attachment, cleared or loaded and blended (read and written).
    ColourAttachment,
    /// A depth attachment (tested and written).
    DepthAttachment,
    /// Sampled, or read as a storage or uniform buffer, by these pipeline stages.
    ShaderRead(vk::PipelineStageFlags),
    /// Written as a storage buffer by these pipeline stages (a compute pass's output).
    ShaderWrite(vk::PipelineStageFlags),
    /// The source or destination of a copy.
    TransferRead,
    TransferWrite,
}

impl Use {
    /// The stages and accesses of this use (what a barrier before it waits for or makes
    /// writes visible to).
    fn scope(self) -> (vk::PipelineStageFlags, vk::AccessFlags) {
        use vk::{AccessFlags as A, PipelineStageFlags as S};
        match self {
            Use::ColourAttachment => (S::COLOR_ATTACHMENT_OUTPUT, A::COLOR_ATTACHMENT_READ | A::COLOR_ATTACHMENT_WRITE),
            Use::DepthAttachment => (
                S::EARLY_FRAGMENT_TESTS | S::LATE_FRAGMENT_TESTS,
                A::DEPTH_STENCIL_ATTACHMENT_READ | A::DEPTH_STENCIL_ATTACHMENT_WRITE,
            ),
            Use::ShaderRead(stages) => (stages, A::SHADER_READ | A::UNIFORM_READ),
            Use::ShaderWrite(stages) => (stages, A::SHADER_WRITE),
            Use::TransferRead => (S::TRANSFER, A::TRANSFER_READ),
            Use::TransferWrite => (S::TRANSFER, A::TRANSFER_WRITE),
        }
    }

    /// The accesses that write, if the use writes.
    fn writes(self) -> Option<vk::AccessFlags> {
        use vk::AccessFlags as A;
        match self {
            Use::ColourAttachment => Some(A::COLOR_ATTACHMENT_WRITE),
            Use::DepthAttachment => Some(A::DEPTH_STENCIL_ATTACHMENT_WRITE),
            Use::TransferWrite => Some(A::TRANSFER_WRITE),
            Use::ShaderWrite(_) => Some(A::SHADER_WRITE),
            Use::ShaderRead(_) | Use::TransferRead => None,
        }
    }
}

/// The pipeline stages that a descriptor set's shader stages run in.
pub fn pipeline_stages(stages: vk::ShaderStageFlags) -> vk::PipelineStageFlags {
    use vk::{PipelineStageFlags as P, ShaderStageFlags as S};
    let mut p = P::empty();
    for (s, q) in [(S::VERTEX, P::VERTEX_SHADER), (S::FRAGMENT, P::FRAGMENT_SHADER), (S::COMPUTE, P::COMPUTE_SHADER)] {
        if stages.contains(s) {
            p |= q;
        }
    }
    p
}

/// What is known about one resource.
#[derive(Clone, Copy, Debug)]
struct State {
    resource: Resource,
    /// The last write's stage and write access (None: no write since tracking began, or since
    /// a full barrier).
    write: Option<(vk::PipelineStageFlags, vk::AccessFlags)>,
    /// The stages and accesses the last write has been made visible to.
    visible: (vk::PipelineStageFlags, vk::AccessFlags),
    /// Stages that read the resource since its last write, and the stages a barrier has since
    /// ordered after all of those reads.
    reads: vk::PipelineStageFlags,
    after_reads: vk::PipelineStageFlags,
}

/// Barriers between a frame's passes, from their declared uses (module doc).
pub struct Tracker {
    states: Vec<State>,
    /// Nothing is known of earlier work: the next pass gets a full barrier (a fresh tracker
    /// knows nothing).
    unknown: bool,
    /// Every barrier is a full one (`set_full_barriers`).
    full_only: bool,
    /// Fault injection for `ci/sync-validation` (`SUNSKY_SYNC_CANARY=drop-barriers`): record
    /// no barrier at all, so the validation layer must report the hazards.
    drop_barriers: bool,
}

/// The barrier a pass needs: source and destination (stages, accesses).
type Scopes = ((vk::PipelineStageFlags, vk::AccessFlags), (vk::PipelineStageFlags, vk::AccessFlags));

/// Knows nothing and holds no table (`new` reserves one).
impl Default for Tracker {
    fn default() -> Self {
        Tracker { states: Vec::new(), unknown: true, full_only: false, drop_barriers: false }
    }
}

impl Tracker {
    /// A tracker for up to `resources` resources, knowing nothing of earlier work.
    pub fn new(resources: usize) -> Self {
        let drop_barriers = std::env::var("SUNSKY_SYNC_CANARY").is_ok_and(|v| v == "drop-barriers");
        Tracker { states: Vec::with_capacity(resources), unknown: true, full_only: false, drop_barriers }
    }

    /// Every barrier a full one, where a pass needs one: the passes as before barriers were
    /// derived (a full barrier between the groups of independent passes), what `sunsky bench
    /// --compare-full-barriers` measures the derived scopes against.
    pub fn set_full_barriers(&mut self, on: bool) {
        self.full_only = on;
        self.unknown = true;
    }

    /// Work this tracker did not see may have run: the next pass gets a full barrier.
    pub fn forget(&mut self) {
        self.unknown = true;
    }

    /// Before work recorded into `cb` that the tracker does not see (its own barriers are
    /// its own): a full barrier now, and the next tracked pass gets one too.
    pub fn untracked(&mut self, core: &VulkanCore, cb: vk::CommandBuffer) {
        super::full_barrier(core, cb);
        self.unknown = true;
    }

    /// Records, into `cb` (recording, outside a rendering pass), the barrier that a pass using
    /// `reads` and `writes` needs after everything tracked so far, and notes its uses.
    pub fn pass(
        &mut self,
        core: &VulkanCore,
        cb: vk::CommandBuffer,
        reads: &[(Resource, Use)],
        writes: &[(Resource, Use)],
    ) {
        let uses = || reads.iter().chain(writes);
        if self.drop_barriers {
            // The canary: nothing recorded, nothing noted.
            return;
        }
        let needed = if self.unknown { None } else { self.needs(uses()) };
        if self.unknown || (self.full_only && needed.is_some()) {
            super::full_barrier(core, cb);
            self.states.clear();
            self.unknown = false;
        } else if let Some((src, dst)) = needed {
            // SAFETY: `cb` is recording outside a rendering pass; the scopes are valid flag sets
            // for the one queue.
            unsafe { core.cmd_memory_barrier(cb, src, dst) };
            self.barrier(src, dst);
        }
        for &(r, u) in uses() {
            self.note(r, u);
        }
    }

    /// The barrier `uses` need (None: no hazard).
    fn needs<'a>(&self, uses: impl Iterator<Item = &'a (Resource, Use)>) -> Option<Scopes> {
        let empty = (vk::PipelineStageFlags::empty(), vk::AccessFlags::empty());
        let (mut src, mut dst) = (empty, empty);
        for &(r, u) in uses {
            let Some(st) = self.states.iter().find(|s| s.resource == r) else { continue };
            let (stage, access) = u.scope();
            if let Some((ws, wa)) = st.write {
                // Read or write after a write not yet visible to this use.
                if !(st.visible.0.contains(stage) && st.visible.1.contains(access)) {
                    src = (src.0 | ws, src.1 | wa);
                    dst = (dst.0 | stage, dst.1 | access);
                }
            }
            // Write after reads not yet ordered before this stage.
            if u.writes().is_some() && !st.reads.is_empty() && !st.after_reads.contains(stage) {
                src.0 |= st.reads;
                dst.0 |= stage;
            }
        }
        (!dst.0.is_empty()).then_some((src, dst))
    }

    /// What a global barrier with these scopes makes known, for every resource: a write in its
    /// source scope, or one an earlier barrier made visible to a stage in it (a dependency
    /// chain), becomes visible to its destination; reads in its source scope, or ordered by an
    /// earlier barrier before a stage in it, become ordered before its destination stages.
    fn barrier(
        &mut self,
        (ss, sa): (vk::PipelineStageFlags, vk::AccessFlags),
        dst: (vk::PipelineStageFlags, vk::AccessFlags),
    ) {
        for st in &mut self.states {
            if let Some((ws, wa)) = st.write {
                if (ss.contains(ws) && sa.contains(wa)) || st.visible.0.intersects(ss) {
                    st.visible = (st.visible.0 | dst.0, st.visible.1 | dst.1);
                }
            }
            if !st.reads.is_empty() && (ss.contains(st.reads) || st.after_reads.intersects(ss)) {
                st.after_reads |= dst.0;
            }
        }
    }

    /// Notes a use (after its barrier).
    fn note(&mut self, r: Resource, u: Use) {
        let (stage, _) = u.scope();
        let i = match self.states.iter().position(|s| s.resource == r) {
            Some(i) => i,
            None => {
                let empty = (vk::PipelineStageFlags::empty(), vk::AccessFlags::empty());
                let fresh = State {
                    resource: r,
                    write: None,
                    visible: empty,
                    reads: vk::PipelineStageFlags::empty(),
                    after_reads: vk::PipelineStageFlags::empty(),
                };
                // Within the reserved table on the frame path (`new`); a larger loop grows it
                // once, in its first frame.
                self.states.push(fresh);
                self.states.len() - 1
            }
        };
        let st = &mut self.states[i];
        match u.writes() {
            Some(wa) => {
                st.write = Some((stage, wa));
                st.visible = (vk::PipelineStageFlags::empty(), vk::AccessFlags::empty());
                st.reads = vk::PipelineStageFlags::empty();
                st.after_reads = vk::PipelineStageFlags::empty();
            }
            None => {
                st.reads |= stage;
                st.after_reads = vk::PipelineStageFlags::empty();
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use vk::{AccessFlags as A, PipelineStageFlags as S};

    fn img(n: u64) -> Resource {
        Resource::Image(vk::Handle::from_raw(n))
    }

    fn fresh() -> Tracker {
        let mut t = Tracker::new(8);
        t.unknown = false;
        t
    }

    /// Records the uses without a device and returns the barrier each pass needed.
    fn run(t: &mut Tracker, reads: &[(Resource, Use)], writes: &[(Resource, Use)]) -> Option<Scopes> {
        let b = t.needs(reads.iter().chain(writes));
        if let Some((s, d)) = b {
            t.barrier(s, d);
        }
        for &(r, u) in reads.iter().chain(writes) {
            t.note(r, u);
        }
        b
    }

    #[test]
    fn read_after_write_waits_for_the_write_and_makes_it_visible() {
        let mut t = fresh();
        let frag = Use::ShaderRead(S::FRAGMENT_SHADER);
        assert_eq!(run(&mut t, &[], &[(img(1), Use::DepthAttachment)]), None, "nothing before it");
        let b = run(&mut t, &[(img(1), frag)], &[(img(2), Use::ColourAttachment)]).expect("RAW");
        assert_eq!(b.0, (S::EARLY_FRAGMENT_TESTS | S::LATE_FRAGMENT_TESTS, A::DEPTH_STENCIL_ATTACHMENT_WRITE));
        assert_eq!(
            b.1,
            (S::FRAGMENT_SHADER, A::SHADER_READ | A::UNIFORM_READ),
            "made visible to sampled, storage and uniform reads"
        );
        // A second reader in the same stage needs nothing more.
        assert_eq!(run(&mut t, &[(img(1), frag)], &[(img(3), Use::ColourAttachment)]), None);
        // A transfer read of the colour target needs its write made visible to transfers.
        let b = run(&mut t, &[(img(2), Use::TransferRead)], &[]).expect("RAW, transfer");
        assert_eq!(b.0, (S::COLOR_ATTACHMENT_OUTPUT, A::COLOR_ATTACHMENT_WRITE));
        assert_eq!(b.1, (S::TRANSFER, A::TRANSFER_READ));
    }

    #[test]
    fn write_after_read_waits_for_the_readers_only() {
        let mut t = fresh();
        let frag = Use::ShaderRead(S::FRAGMENT_SHADER);
        run(&mut t, &[], &[(img(1), Use::DepthAttachment)]);
        run(&mut t, &[(img(1), frag)], &[(img(2), Use::ColourAttachment)]);
        // Rewriting the map (next frame's sun map): wait for its reader, no memory dependency
        // beyond the earlier write's (already visible to depth tests? no: to fragment reads).
        let b = run(&mut t, &[], &[(img(1), Use::DepthAttachment)]).expect("WAR and WAW");
        assert!(b.0 .0.contains(S::FRAGMENT_SHADER), "waits for the reader: {b:?}");
        assert!(b.1 .0.contains(S::EARLY_FRAGMENT_TESTS));
        // Independent passes need no barrier between them: two maps written one after another.
        let mut t = fresh();
        assert_eq!(run(&mut t, &[], &[(img(5), Use::DepthAttachment)]), None);
        assert_eq!(run(&mut t, &[], &[(img(6), Use::DepthAttachment)]), None);
    }

    #[test]
    fn dependency_chains_carry_earlier_orderings() {
        let frag = Use::ShaderRead(S::FRAGMENT_SHADER);
        let depth_stages = S::EARLY_FRAGMENT_TESTS | S::LATE_FRAGMENT_TESTS;
        let colour_rw = A::COLOR_ATTACHMENT_READ | A::COLOR_ATTACHMENT_WRITE;
        // 1 written and read in fragment shaders, then two barriers as a frame has them: fragment
        // -> depth tests (before a sun map is rewritten), depth tests -> colour output (before
        // a pass reads that map). The second continues the first: 1 may be rewritten as colour.
        let chained = |first: bool| {
            let mut t = fresh();
            run(&mut t, &[], &[(img(1), Use::ColourAttachment)]);
            run(&mut t, &[(img(1), frag)], &[]).expect("RAW");
            if first {
                t.barrier((S::FRAGMENT_SHADER, A::empty()), (depth_stages, A::empty()));
            }
            t.barrier((depth_stages, A::DEPTH_STENCIL_ATTACHMENT_WRITE), (S::COLOR_ATTACHMENT_OUTPUT, colour_rw));
            run(&mut t, &[], &[(img(1), Use::ColourAttachment)])
        };
        assert_eq!(chained(true), None, "ordered by the chain");
        let b = chained(false).expect("no chain: WAR and WAW");
        assert!(b.0 .0.contains(S::FRAGMENT_SHADER | S::COLOR_ATTACHMENT_OUTPUT), "{b:?}");
    }

    #[test]
    fn write_after_write_is_ordered() {
        let mut t = fresh();
        run(&mut t, &[], &[(img(1), Use::ColourAttachment)]);
        let b = run(&mut t, &[], &[(img(1), Use::ColourAttachment)]).expect("WAW");
        assert_eq!(b.0, (S::COLOR_ATTACHMENT_OUTPUT, A::COLOR_ATTACHMENT_WRITE));
    }
}
