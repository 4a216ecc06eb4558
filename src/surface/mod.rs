//! Stage `surface`: from masks and stacks to triangle meshes. So far the
//! iso-surface extractor ([`marching`]) that the rest of the stage builds on.

pub mod marching;
