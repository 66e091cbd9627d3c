//! Resources kept between pools made one after another (kajiya's transient cache): photo mode
//! makes a dozen renderers for one photo (the sky's candidates, the sun search, the coarse
//! check, the after view, the bounce light), each with a pool of the same few descriptions. A
//! pool made with a `TransientPool` (`ImagePool::with_transients`) takes an image or buffer of
//! the same description from it before it makes one, and gives every resource back when it
//! drops, instead of destroying it; the transient pool destroys what it holds when its last
//! handle drops, after every pool that used it.
//!
//! Nothing is shared while in use: a pool's resources are its own from creation to its drop,
//! and its owner has waited for every submission that used them before it drops (the pool's
//! rule). A resource given back holds whatever its last user left in it: every pass writes or
//! clears what it later reads (Vulkan promises no contents either), and set-up moves images
//! from UNDEFINED again, discarding them.

use super::resource::{BufferDesc, ImageDesc, PoolBuffer, PoolImage};
use crate::vk::VulkanCore;
use std::collections::HashMap;
use std::sync::{Arc, Mutex};

struct Free {
    core: Arc<VulkanCore>,
    images: HashMap<ImageDesc, Vec<PoolImage>>,
    buffers: HashMap<BufferDesc, Vec<PoolBuffer>>,
    /// Resources taken from here instead of made, and given back.
    reused: u64,
    returned: u64,
}

/// A description-keyed cache of pool resources (module doc). Cloning shares it.
#[derive(Clone)]
pub struct TransientPool(Arc<Mutex<Free>>);

impl TransientPool {
    pub fn new(core: Arc<VulkanCore>) -> TransientPool {
        TransientPool(Arc::new(Mutex::new(Free {
            core,
            images: HashMap::new(),
            buffers: HashMap::new(),
            reused: 0,
            returned: 0,
        })))
    }

    fn free(&self) -> std::sync::MutexGuard<'_, Free> {
        self.0.lock().unwrap_or_else(|e| e.into_inner())
    }

    /// An image of exactly `desc`, if one was given back.
    pub(crate) fn take_image(&self, desc: &ImageDesc) -> Option<PoolImage> {
        let mut f = self.free();
        let img = f.images.get_mut(desc)?.pop()?;
        f.reused += 1;
        Some(img)
    }

    /// A buffer of exactly `desc`, if one was given back.
    pub(crate) fn take_buffer(&self, desc: &BufferDesc) -> Option<PoolBuffer> {
        let mut f = self.free();
        let buf = f.buffers.get_mut(desc)?.pop()?;
        f.reused += 1;
        Some(buf)
    }

    /// Keeps `img` for the next pool that asks for its description.
    pub(crate) fn give_image(&self, img: PoolImage) {
        let mut f = self.free();
        f.returned += 1;
        f.images.entry(img.desc).or_default().push(img);
    }

    /// Keeps `buf` (made with `desc`) for the next pool that asks for it.
    pub(crate) fn give_buffer(&self, desc: BufferDesc, buf: PoolBuffer) {
        let mut f = self.free();
        f.returned += 1;
        f.buffers.entry(desc).or_default().push(buf);
    }

    /// Resources taken from here instead of made, and resources held now.
    pub fn counts(&self) -> (u64, usize) {
        let f = self.free();
        (f.reused, f.images.values().map(Vec::len).sum::<usize>() + f.buffers.values().map(Vec::len).sum::<usize>())
    }
}

impl std::fmt::Debug for TransientPool {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        let (reused, held) = self.counts();
        write!(f, "TransientPool {{ reused: {reused}, held: {held} }}")
    }
}

/// Two handles are equal when they share one cache.
impl PartialEq for TransientPool {
    fn eq(&self, other: &Self) -> bool {
        Arc::ptr_eq(&self.0, &other.0)
    }
}

impl Drop for Free {
    fn drop(&mut self) {
        // Every pool that used this cache has dropped (each holds a handle) and gave its
        // resources back after its owner waited for them: none is in use.
        for img in self.images.drain().flat_map(|(_, v)| v) {
            img.destroy(&self.core);
        }
        for buf in self.buffers.drain().flat_map(|(_, v)| v) {
            buf.destroy(&self.core);
        }
    }
}
