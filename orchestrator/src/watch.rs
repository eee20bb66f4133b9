//! The live terminal view of a paced run (`orchestrator run --watch`): the
//! grid, the robot's true cell, its belief as shading, the UAVs and their
//! views, the ones asked this step and the budget spent.
//!
//! Pure rendering: [`render`] turns a [`Frame`] into text; the run loop
//! prints it.
