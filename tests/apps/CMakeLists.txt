# End-to-end tests of arapd-data (apps.data_*): every subcommand on tiny inputs, and every bad
# input of issue 3 ("## Bad input") exits 2 with a message naming the file, leaving no output
# folder. Each test runs one command through run_data_check.cmake; fixtures chain the ones that
# read a folder another test wrote, so `ctest -R apps.data_info_human` makes the folder first.
set(ARAPD_DATA_IN "${PROJECT_SOURCE_DIR}/tests/data/arapd-data")
set(ARAPD_DATA_WORK "${CMAKE_CURRENT_BINARY_DIR}/data-work")
file(MAKE_DIRECTORY "${ARAPD_DATA_WORK}")

# arapd_data_test(<name> ARGS <arapd-data arguments...> [EXPECT code] [REGEX re] [FORBID re]
#                 [ABSENT path] [COUNT_DIR dir COUNT n] [COPY_FROM dir COPY_TO dir]
#                 [DELETE file] [CLEAN path] [SETUP fixture] [REQUIRES fixtures...]
#                 [SKIP_UNLESS file] [PROGRAM target] [PREFIX prefix])
# PROGRAM runs another program than arapd-data (arapd-train, arapd-sample); PREFIX replaces the
# test-name prefix "data_".
function(arapd_data_test name)
  cmake_parse_arguments(T ""
                        "EXPECT;REGEX;FORBID;ABSENT;COUNT_DIR;COUNT;COPY_FROM;COPY_TO;DELETE;CLEAN;SETUP;SKIP_UNLESS;PROGRAM;PREFIX"
                        "ARGS;REQUIRES" ${ARGN})
  if(NOT DEFINED T_PROGRAM)
    set(T_PROGRAM arapd-data)
  endif()
  if(DEFINED T_PREFIX)
    set(test apps.${T_PREFIX}${name})
  else()
    set(test apps.data_${name})
  endif()
  set(defs "-DEXE=$<TARGET_FILE:${T_PROGRAM}>")
  foreach(var EXPECT REGEX FORBID ABSENT COUNT_DIR COUNT COPY_FROM COPY_TO DELETE CLEAN)
    if(DEFINED T_${var})
      list(APPEND defs "-D${var}=${T_${var}}")
    endif()
  endforeach()
  set(check ${CMAKE_COMMAND} ${defs} -P "${CMAKE_CURRENT_SOURCE_DIR}/run_data_check.cmake" --
            ${T_ARGS})
  if(DEFINED T_SKIP_UNLESS)
    # Exit 77 (skipped) when an optional system file (assimp-testmodels) is not installed.
    add_test(NAME ${test}
             COMMAND sh -c "test -f \"$0\" || { echo \"skipped: $0 is not installed\"; exit 77; }; exec \"$@\""
                     "${T_SKIP_UNLESS}" ${check})
    set_tests_properties(${test} PROPERTIES SKIP_RETURN_CODE 77)
  else()
    add_test(NAME ${test} COMMAND ${check})
  endif()
  set_tests_properties(${test} PROPERTIES TIMEOUT 300)
  if(DEFINED T_SETUP)
    set_tests_properties(${test} PROPERTIES FIXTURES_SETUP ${T_SETUP})
  endif()
  if(DEFINED T_REQUIRES)
    set_tests_properties(${test} PROPERTIES FIXTURES_REQUIRED "${T_REQUIRES}")
  endif()
endfunction()

set(in "${ARAPD_DATA_IN}")
set(work "${ARAPD_DATA_WORK}")

# ---- usage ----
arapd_data_test(help ARGS --help REGEX "make.*import.*points.*info.*validate.*export")
arapd_data_test(help_make ARGS make --help REGEX "--count.*--vertices.*--seed.*--out.*--bvh")
arapd_data_test(no_subcommand ARGS EXPECT 2 REGEX "subcommand is required")

# ---- built-in families: make, info, validate, export, points ----
arapd_data_test(make_human SETUP data_human
                ARGS make human --count 4 --vertices 300 --seed 1 --out "${work}/human" --overwrite
                REGEX "wrote 4 shapes \\(mesh")
arapd_data_test(info_human REQUIRES data_human ARGS info "${work}/human"
                REGEX "kind: +mesh.*family: +human.*shapes: +4.*body model: +yes")
arapd_data_test(validate_human REQUIRES data_human ARGS validate "${work}/human"
                REGEX "OK: .*\\(4 mesh shapes of [0-9]+ points, body model")
arapd_data_test(export_human REQUIRES data_human
                ARGS export "${work}/human" --format ply --out "${work}/human-ply" --overwrite
                REGEX "wrote 4 ply meshes" COUNT_DIR "${work}/human-ply" COUNT 4)
arapd_data_test(make_animal SETUP data_animal
                ARGS make animal --count 4 --vertices 300 --seed 2 --test-fraction 0.25
                     --out "${work}/animal" --overwrite
                REGEX "wrote 4 shapes \\(mesh.*3 train / 1 test")
arapd_data_test(info_animal REQUIRES data_animal ARGS info "${work}/animal"
                REGEX "kind: +mesh.*family: +animal.*split: +3 train, 1 test.*body model: +yes")
arapd_data_test(validate_animal REQUIRES data_animal ARGS validate "${work}/animal"
                REGEX "OK: ")
arapd_data_test(export_animal_train REQUIRES data_animal
                ARGS export "${work}/animal" --format obj --split train --out "${work}/animal-obj"
                     --overwrite
                REGEX "wrote 3 obj meshes" COUNT_DIR "${work}/animal-obj" COUNT 3)
arapd_data_test(points_human SETUP data_human_points REQUIRES data_human
                ARGS points --in "${work}/human" --out "${work}/human-points" --points 256
                     --seed 3 --overwrite
                REGEX "wrote 4 shapes \\(points, 256 points, normals")
arapd_data_test(info_points REQUIRES data_human_points ARGS info "${work}/human-points"
                REGEX "kind: +points.*family: +human.*points: +256 per shape, with normals")
arapd_data_test(validate_points REQUIRES data_human_points ARGS validate "${work}/human-points"
                REGEX "OK: ")
arapd_data_test(export_points REQUIRES data_human_points
                ARGS export "${work}/human-points" --format xyz --shapes 0,2-3
                     --out "${work}/human-xyz" --overwrite
                COUNT_DIR "${work}/human-xyz" COUNT 3)
arapd_data_test(points_partial_noise REQUIRES data_animal
                ARGS points --in "${work}/animal" --out "${work}/animal-partial" --points 128
                     --partial --noise 0.001 --overwrite
                REGEX "wrote 4 shapes \\(points, 128 points")

# ---- importers ----
arapd_data_test(import_obj_folder SETUP data_tetra
                ARGS import --in "${in}/tetra_folder" --out "${work}/tetra" --overwrite
                REGEX "import \\(obj-folder\\): wrote 3 shapes \\(mesh, 4 vertices, 4 faces")
arapd_data_test(validate_tetra REQUIRES data_tetra ARGS validate "${work}/tetra" REGEX "OK: ")
arapd_data_test(export_tetra REQUIRES data_tetra
                ARGS export "${work}/tetra" --format obj --out "${work}/tetra-obj" --overwrite
                COUNT_DIR "${work}/tetra-obj" COUNT 3)
arapd_data_test(import_normalized
                ARGS import --in "${in}/tetra_folder" --out "${work}/tetra-normalized"
                     --normalize-height 1.7 --up-axis z --overwrite
                REGEX "wrote 3 shapes")
arapd_data_test(import_npy
                ARGS import --in "${in}/stack.npy" --template "${in}/tetra.obj"
                     --out "${work}/stack" --overwrite
                REGEX "import \\(npy\\): wrote 2 shapes \\(mesh, 4 vertices")
arapd_data_test(import_xyz_folder
                ARGS import --in "${in}/point_folder" --out "${work}/xyz" --overwrite
                REGEX "import \\(points\\): wrote 2 shapes \\(points, 6 points")
arapd_data_test(import_ply_points_auto
                ARGS import --in "${in}/ply_points" --out "${work}/ply-points" --overwrite
                REGEX "import \\(points\\): wrote 2 shapes \\(points, 5 points")
arapd_data_test(import_md2_sydney SKIP_UNLESS "/usr/share/assimp/models/MD2/sydney.md2"
                ARGS import --in /usr/share/assimp/models/MD2/sydney.md2 --out "${work}/sydney"
                     --overwrite
                REGEX "import \\(md2\\): wrote 198 shapes \\(mesh")

# ---- bad input: exit 2, a message naming the file, no output folder ----
arapd_data_test(bad_empty_file
                ARGS import --in "${in}/empty_file" --out "${work}/bad-empty"
                EXPECT 2 REGEX "shape_1\\.obj' is empty" ABSENT "${work}/bad-empty")
arapd_data_test(bad_truncated_npy
                ARGS import --in "${in}/truncated.npy" --template "${in}/tetra.obj"
                     --out "${work}/bad-truncated"
                EXPECT 2 REGEX "truncated\\.npy' is truncated" ABSENT "${work}/bad-truncated")
arapd_data_test(bad_nan_obj
                ARGS import --in "${in}/nan_obj" --out "${work}/bad-nan"
                EXPECT 2 REGEX "nan_obj/shape_1\\.obj" ABSENT "${work}/bad-nan")
arapd_data_test(bad_mixed_connectivity
                ARGS import --in "${in}/mixed_connectivity" --out "${work}/bad-mixed"
                EXPECT 2 REGEX "shape_2\\.obj' face [0-9]+ is .*expected" FORBID "shape_3"
                ABSENT "${work}/bad-mixed")
arapd_data_test(bad_missing_vertices_validate REQUIRES data_tetra
                COPY_FROM "${work}/tetra" COPY_TO "${work}/missing-vertices-1"
                DELETE "${work}/missing-vertices-1/vertices.npy"
                ARGS validate "${work}/missing-vertices-1"
                EXPECT 2 REGEX "missing-vertices-1/vertices\\.npy")
arapd_data_test(bad_missing_vertices_export REQUIRES data_tetra
                COPY_FROM "${work}/tetra" COPY_TO "${work}/missing-vertices-2"
                DELETE "${work}/missing-vertices-2/vertices.npy"
                ARGS export "${work}/missing-vertices-2" --out "${work}/bad-export"
                EXPECT 2 REGEX "missing-vertices-2/vertices\\.npy" ABSENT "${work}/bad-export")
arapd_data_test(bad_missing_vertices_points REQUIRES data_tetra
                COPY_FROM "${work}/tetra" COPY_TO "${work}/missing-vertices-3"
                DELETE "${work}/missing-vertices-3/vertices.npy"
                ARGS points --in "${work}/missing-vertices-3" --out "${work}/bad-points"
                EXPECT 2 REGEX "missing-vertices-3/vertices\\.npy" ABSENT "${work}/bad-points")
arapd_data_test(bad_bvh_no_frames
                ARGS make human --count 4 --vertices 300 --bvh "${in}/no_frames.bvh"
                     --out "${work}/bad-bvh"
                EXPECT 2 REGEX "no_frames\\.bvh" ABSENT "${work}/bad-bvh")
arapd_data_test(bad_unknown_format
                ARGS import --in "${in}/tetra_folder" --format stl --out "${work}/bad-format"
                EXPECT 2 REGEX "--format: stl not in" ABSENT "${work}/bad-format")
arapd_data_test(bad_unknown_export_format REQUIRES data_tetra
                ARGS export "${work}/tetra" --format stl --out "${work}/bad-export-format"
                EXPECT 2 REGEX "--format: stl not in" ABSENT "${work}/bad-export-format")
arapd_data_test(bad_npy_without_template
                ARGS import --in "${in}/stack.npy" --out "${work}/bad-no-template"
                EXPECT 2 REGEX "--template.*stack\\.npy" ABSENT "${work}/bad-no-template")
arapd_data_test(bad_shape_index REQUIRES data_tetra
                ARGS export "${work}/tetra" --shapes 0,7 --out "${work}/bad-shapes"
                EXPECT 2 REGEX "--shapes: shape 7 is out of range" ABSENT "${work}/bad-shapes")
arapd_data_test(bad_out_not_empty REQUIRES data_tetra
                ARGS import --in "${in}/tetra_folder" --out "${work}/tetra"
                EXPECT 2 REGEX "tetra' exists and is not empty; pass --overwrite")
arapd_data_test(bad_missing_input_folder
                ARGS points --in "${in}/../arapd-data-missing" --out "${work}/bad-points-in"
                EXPECT 2 REGEX "arapd-data-missing' is not a folder" ABSENT "${work}/bad-points-in")
arapd_data_test(bad_body_model REQUIRES data_human
                COPY_FROM "${work}/human" COPY_TO "${work}/bad-body-model"
                DELETE "${work}/bad-body-model/skin_weights.npy"
                ARGS validate "${work}/bad-body-model"
                EXPECT 2 REGEX "1 problem:.*bad-body-model/skin_weights\\.npy")

# ---- arapd-train / arapd-sample (apps.train_*, apps.sample_*): Stage I on a tiny collection
# with configs/tiny.toml, then every sampling mode on the run; bad input exits 2, writes nothing.
set(tiny "${PROJECT_SOURCE_DIR}/configs/tiny.toml")
set(learn_in "${PROJECT_SOURCE_DIR}/tests/data/learn")
arapd_data_test(make_data PREFIX train_ SETUP train_data
                ARGS make human --count 12 --vertices 300 --seed 3 --out "${work}/train-data"
                     --overwrite
                REGEX "wrote 12 shapes")
arapd_data_test(tiny PREFIX train_ PROGRAM arapd-train SETUP train_run REQUIRES train_data
                CLEAN "${work}/train-run"
                ARGS --config "${tiny}" --data "${work}/train-data" --out "${work}/train-run"
                REGEX "stage I autoencoder: done, 3 epochs.*sigma_data = .*stage I done")
# The shipped quality and paper configs (networks of their own sizes) run on the CPU for a
# step or two: one epoch of each phase on the small collection.
foreach(config quality paper)
  arapd_data_test(${config}_config PREFIX train_ PROGRAM arapd-train REQUIRES train_data
                  CLEAN "${work}/train-${config}"
                  ARGS --config "${PROJECT_SOURCE_DIR}/configs/${config}.toml"
                       --data "${work}/train-data" --out "${work}/train-${config}"
                       --set autoencoder.epochs=1 --set diffusion.epochs=1 --set diffusion.repeats=1
                  REGEX "stage I autoencoder: done, 1 epoch .*stage I done")
endforeach()
arapd_data_test(resume_finished PREFIX train_ PROGRAM arapd-train REQUIRES train_run
                ARGS --resume --out "${work}/train-run" REGEX "resuming .* at done")
arapd_data_test(unknown_field PREFIX train_ PROGRAM arapd-train REQUIRES train_data
                ARGS --config "${learn_in}/unknown_field.toml" --data "${work}/train-data"
                     --out "${work}/train-bad"
                EXPECT 2 REGEX "unknown field autoencoder.latent_dimm" ABSENT "${work}/train-bad")
arapd_data_test(points_data PREFIX train_ PROGRAM arapd-train REQUIRES data_human_points
                ARGS --config "${tiny}" --data "${work}/human-points" --out "${work}/train-bad"
                EXPECT 2 REGEX "kind is \"points\"" ABSENT "${work}/train-bad")
# The implicit path (issue 18): Stage I on the point clouds with configs/implicit-tiny.toml,
# random surfaces meshed from it; --stage all (issue 19: on 4 clouds whose 17^3 meshes all fail
# the genus gate, so eta = 0 and Stage III has no synthetic term); an implicit config on
# a mesh dataset and the mesh path's ARAPReg baseline are refused before anything is written.
set(implicit_tiny "${PROJECT_SOURCE_DIR}/configs/implicit-tiny.toml")
arapd_data_test(implicit PREFIX train_ PROGRAM arapd-train SETUP train_implicit
                REQUIRES data_human_points CLEAN "${work}/train-implicit"
                ARGS --config "${implicit_tiny}" --data "${work}/human-points"
                     --out "${work}/train-implicit"
                REGEX "training shapes of 256 points with normals.*stage I done")
arapd_data_test(implicit_mesh_data PREFIX train_ PROGRAM arapd-train REQUIRES train_data
                ARGS --config "${implicit_tiny}" --data "${work}/train-data" --out "${work}/train-bad"
                EXPECT 2 REGEX "kind is \"mesh\", but config .*implicit-tiny.toml.*\"implicit\""
                ABSENT "${work}/train-bad")
arapd_data_test(implicit_stage_all PREFIX train_ PROGRAM arapd-train REQUIRES data_human_points
                CLEAN "${work}/train-implicit-all"
                ARGS --config "${implicit_tiny}" --data "${work}/human-points"
                     --out "${work}/train-implicit-all" --stage all
                REGEX "stage II round 1/2.*stage III round 2/2.*alternation done \\(2 rounds\\)")
arapd_data_test(implicit_arapreg PREFIX train_ PROGRAM arapd-train REQUIRES data_human_points
                ARGS --config "${implicit_tiny}" --data "${work}/human-points"
                     --out "${work}/train-bad" --stage all --variant ARAPReg
                EXPECT 2 REGEX "--variant ARAPReg: a baseline of the mesh path"
                ABSENT "${work}/train-bad")
# Table 2's baselines (issue 19): SALD (a VAE with SALD's sign-agnostic term, prior sampling)
# and GenCorres (SALD plus ARAPReg's l_reg through the implicit regularizer in its last epochs)
# from the CLI; arapd-eval measures the SALD run like any implicit run.
arapd_data_test(implicit_sald PREFIX train_ PROGRAM arapd-train SETUP train_implicit_sald
                REQUIRES data_human_points CLEAN "${work}/train-implicit-sald"
                ARGS --config "${implicit_tiny}" --data "${work}/human-points"
                     --out "${work}/train-implicit-sald" --stage all --variant SALD
                REGEX "stage I autoencoder: done, 5 epochs.*stage I done.*no alternation")
arapd_data_test(implicit_gencorres PREFIX train_ PROGRAM arapd-train REQUIRES data_human_points
                CLEAN "${work}/train-implicit-gencorres"
                ARGS --config "${implicit_tiny}" --data "${work}/human-points"
                     --out "${work}/train-implicit-gencorres" --variant GenCorres
                     --set autoencoder.arap_samples=1
                REGEX "stage I autoencoder: done, 5 epochs.*stage I done")
arapd_data_test(eval_implicit_sald PREFIX train_ PROGRAM arapd-eval REQUIRES train_implicit_sald
                ARGS --run "${work}/train-implicit-sald" --samples 2 --reference 4
                REGEX "sampled and meshed 2 surfaces.*d_W: 2 surfaces x 4 fresh human shapes")
arapd_data_test(sample_implicit PREFIX train_ PROGRAM arapd-sample REQUIRES train_implicit
                CLEAN "${work}/samples-implicit"
                ARGS --run "${work}/train-implicit" --n 2 --out "${work}/samples-implicit"
                REGEX "wrote 2 random surfaces" COUNT_DIR "${work}/samples-implicit" COUNT 4)
# implicit-paper.toml (PointNet++ SSG, 8 x 512 decoder) runs a step on clouds of 2048 points,
# with fewer decoder points per step so that it stays a CI step; implicit-demo on clouds of 256
# points, fewer than its encoder samples, is refused before anything is written.
arapd_data_test(points_views REQUIRES data_human CLEAN "${work}/human-views"
                ARGS points --in "${work}/human" --out "${work}/human-views" --points 64
                     --partial --views 3 --seed 2
                REGEX "wrote 12 shapes \\(points, 64 points")
arapd_data_test(points_views_need_partial REQUIRES data_human
                ARGS points --in "${work}/human" --out "${work}/bad-views" --views 3
                EXPECT 2 REGEX "--views 3: several views per shape are partial views; add --partial"
                ABSENT "${work}/bad-views")
arapd_data_test(points_human_2048 SETUP data_human_points_2048 REQUIRES data_human
                ARGS points --in "${work}/human" --out "${work}/human-points-2048" --points 2048
                     --seed 3 --overwrite
                REGEX "wrote 4 shapes \\(points, 2048 points")
arapd_data_test(implicit_paper_config PREFIX train_ PROGRAM arapd-train
                REQUIRES data_human_points_2048 CLEAN "${work}/train-implicit-paper"
                ARGS --config "${PROJECT_SOURCE_DIR}/configs/implicit-paper.toml"
                     --data "${work}/human-points-2048" --out "${work}/train-implicit-paper"
                     --set autoencoder.epochs=1 --set diffusion.epochs=1
                     --set implicit.surface_points=64 --set implicit.far_samples=16
                REGEX "stage I autoencoder: done, 1 epoch .*stage I done")
arapd_data_test(implicit_too_few_points PREFIX train_ PROGRAM arapd-train
                REQUIRES data_human_points
                ARGS --config "${PROJECT_SOURCE_DIR}/configs/implicit-demo.toml"
                     --data "${work}/human-points" --out "${work}/train-bad"
                EXPECT 2 REGEX "clouds of 256 points, fewer than the config's implicit.encoder_points \\(1024\\)"
                ABSENT "${work}/train-bad")
arapd_data_test(eval_implicit PREFIX train_ PROGRAM arapd-eval REQUIRES train_implicit
                ARGS --run "${work}/train-implicit" --samples 3 --reference 4
                     --json "${work}/eval-implicit.json"
                REGEX "sampled and meshed 3 surfaces.*d_W: 3 surfaces x 4 fresh human shapes, 256 samples each.*e_t: 3 fits in.*r_deform of [0-9]+ surfaces \\([0-9]+ gated\\)")
# --grid-levels meshes at another resolution than the run's (implicit-tiny: 9 coarse, 2 halvings,
# 33^3): 1 halving, 17^3; the line counts the floaters meshing removed (min_component_fraction).
arapd_data_test(eval_implicit_grid PREFIX train_ PROGRAM arapd-eval REQUIRES train_implicit
                ARGS --run "${work}/train-implicit" --samples 2 --reference 0 --grid-levels 1
                REGEX "2 samples \\([0-9]+ empty; meshed at 17\\^3\\); meshing removed [0-9]+ \\(test\\) / [0-9]+ \\(samples\\) components under 1.0% of the largest's area")
# Conditional generation (issue 20): a conditional model on a copy of the tiny run, completions
# of the held-out test views and of a scan file, the completion metrics; a run without a
# conditional model and bad scans are refused, writing nothing.
arapd_data_test(conditional PREFIX train_ PROGRAM arapd-train SETUP train_conditional
                REQUIRES train_run COPY_FROM "${work}/train-run" COPY_TO "${work}/train-conditional"
                ARGS --stage conditional --run "${work}/train-conditional"
                REGEX "conditional \\(p_data\\).*conditional round 1.*conditional model: .*conditional/final\\.pt \\(1 round")
arapd_data_test(conditional_bad_set PREFIX train_ PROGRAM arapd-train REQUIRES train_run
                COPY_FROM "${work}/train-run" COPY_TO "${work}/train-conditional-bad"
                ARGS --stage conditional --run "${work}/train-conditional-bad"
                     --set stages.rounds=3
                EXPECT 2 REGEX "only conditional\\.\\* fields can be set"
                ABSENT "${work}/train-conditional-bad/conditional")
arapd_data_test(complete_test PREFIX train_ PROGRAM arapd-complete SETUP complete_test
                REQUIRES train_conditional CLEAN "${work}/complete-test"
                ARGS --run "${work}/train-conditional" --reconstruct-test --n 2 --shapes 2
                     --out "${work}/complete-test"
                REGEX "1 scan x 2 completions: error mean-of-n [0-9.]+ mm, best-of-n [0-9.]+ mm.*wrote 1 completed test view"
                COUNT_DIR "${work}/complete-test" COUNT 1)
arapd_data_test(complete_scan PREFIX train_ PROGRAM arapd-complete REQUIRES complete_test
                CLEAN "${work}/complete-scan"
                ARGS --run "${work}/train-conditional" --n 3
                     --points "${work}/complete-test/test_00004_view0/scan.ply"
                     --out "${work}/complete-scan"
                REGEX "wrote 3 completions of 64 scan points: mean scan-to-completion distance [0-9]"
                COUNT_DIR "${work}/complete-scan" COUNT 6)
arapd_data_test(complete_no_model PREFIX train_ PROGRAM arapd-complete REQUIRES train_run
                ARGS --run "${work}/train-run" --reconstruct-test --out "${work}/complete-bad"
                EXPECT 2 REGEX "no conditional model .*train one with arapd-train --stage conditional --run"
                ABSENT "${work}/complete-bad")
arapd_data_test(complete_scan_mm PREFIX train_ PROGRAM arapd-complete REQUIRES train_conditional
                ARGS --run "${work}/train-conditional" --points "${learn_in}/scan_mm.xyz"
                     --out "${work}/complete-bad"
                EXPECT 2 REGEX "scan_mm\\.xyz.*outside the training shapes' box.*collection's units and frame"
                ABSENT "${work}/complete-bad")
arapd_data_test(complete_scan_few PREFIX train_ PROGRAM arapd-complete REQUIRES train_conditional
                ARGS --run "${work}/train-conditional" --points "${learn_in}/scan_few.xyz"
                     --out "${work}/complete-bad"
                EXPECT 2 REGEX "scan_few\\.xyz.*5 points; a scan needs at least 16"
                ABSENT "${work}/complete-bad")
arapd_data_test(eval_conditional PREFIX train_ PROGRAM arapd-eval REQUIRES train_conditional
                ARGS --run "${work}/train-conditional" --conditional --n 2 --shapes 3
                     --json "${work}/eval-conditional.json"
                REGEX "1 scan x 2 completions: error mean-of-n [0-9.]+ mm, best-of-n [0-9.]+ mm, diversity [0-9.]+ mm, scan-to-completion [0-9.]+ mm")
# --stage all: Stage I then tiny.toml's 2 rounds of stages II/III, per-round checkpoints, the
# final checkpoint that arapd-sample loads; an ablation through --set; a bad --set is refused.
arapd_data_test(stage_all PREFIX train_ PROGRAM arapd-train SETUP train_all REQUIRES train_data
                CLEAN "${work}/train-all"
                ARGS --config "${tiny}" --data "${work}/train-data" --out "${work}/train-all"
                     --stage all
                REGEX "round 1/2 done: l_reg [0-9].*round 2/2 done.*alternation done \\(2 rounds\\); checkpoint .*final\\.pt")
arapd_data_test(sample_final PREFIX train_ PROGRAM arapd-sample REQUIRES train_all
                CLEAN "${work}/samples-all"
                ARGS --run "${work}/train-all" --n 2 --out "${work}/samples-all"
                REGEX "wrote 2 random shapes" COUNT_DIR "${work}/samples-all" COUNT 4)
arapd_data_test(ablation_set PREFIX train_ PROGRAM arapd-train REQUIRES train_data
                CLEAN "${work}/train-alterdiff"
                ARGS --config "${tiny}" --data "${work}/train-data" --out "${work}/train-alterdiff"
                     --stage all --set diffusion.generator=rectified_flow --set stages.rounds=1
                REGEX "round 1/1 done.*alternation done")
# --variant (issue 16): NoReg gets the rounds' epochs in Stage I (tiny.toml: 3 + 2 x 1); an
# unknown name is refused naming the accepted ones, before anything is written.
arapd_data_test(variant_noreg PREFIX train_ PROGRAM arapd-train REQUIRES train_data
                CLEAN "${work}/train-noreg"
                ARGS --config "${tiny}" --data "${work}/train-data" --out "${work}/train-noreg"
                     --stage all --variant NoReg
                REGEX "stage I autoencoder.* 5/5.*stages.rounds = 0: no alternation")
arapd_data_test(variant_unknown PREFIX train_ PROGRAM arapd-train REQUIRES train_data
                ARGS --config "${tiny}" --data "${work}/train-data" --out "${work}/train-bad"
                     --variant noreg
                EXPECT 2 REGEX "unknown variant 'noreg' \\(expected one of ARAPDiffusion, NoReg"
                ABSENT "${work}/train-bad")
# Stage III's r_deform scoring and the per-round d_W estimate on the Vulkan backend (lavapipe in
# CI); skipped only where no Vulkan device exists at all.
add_test(NAME apps.train_stage_all_vulkan
         COMMAND sh -c "rm -rf \"$0\" && exec \"$@\"" "${work}/train-all-vulkan"
                 $<TARGET_FILE:arapd-train> --config "${tiny}" --data "${work}/train-data"
                 --out "${work}/train-all-vulkan" --stage all --set stages.rounds=1
                 --gpu-backend vulkan)
set_tests_properties(apps.train_stage_all_vulkan PROPERTIES
                     FIXTURES_REQUIRED train_data
                     PASS_REGULAR_EXPRESSION "geometry kernels on vulkan.*round 1/1 done: l_reg [0-9].*d_W ~ [0-9]"
                     SKIP_REGULAR_EXPRESSION "no usable Vulkan device;arapd has no Vulkan;loader supports only")
arapd_data_test(bad_set PREFIX train_ PROGRAM arapd-train REQUIRES train_data
                ARGS --config "${tiny}" --data "${work}/train-data" --out "${work}/train-bad"
                     --set stages.roundz=1
                EXPECT 2 REGEX "unknown field stages.roundz" ABSENT "${work}/train-bad")
# --gpu-backend is parsed once, by the program: an unknown name is a usage error.
arapd_data_test(bad_backend PREFIX train_ PROGRAM arapd-train REQUIRES train_data
                ARGS --config "${tiny}" --data "${work}/train-data" --out "${work}/train-bad"
                     --gpu-backend metal
                EXPECT 2 REGEX "unknown GPU backend 'metal'" ABSENT "${work}/train-bad")
# Only against a CPU-only LibTorch (Debian's): with the CUDA LibTorch of a GPU machine
# (scripts/gpu-build.sh) --gpu-backend cuda trains.
if(NOT TARGET torch_cuda AND NOT TARGET c10_cuda)
  arapd_data_test(no_cuda PREFIX train_ PROGRAM arapd-train REQUIRES train_data
                  ARGS --config "${tiny}" --data "${work}/train-data" --out "${work}/train-bad"
                       --gpu-backend cuda
                  EXPECT 2 REGEX "no usable CUDA device" ABSENT "${work}/train-bad")
endif()
arapd_data_test(random PREFIX sample_ PROGRAM arapd-sample REQUIRES train_run
                CLEAN "${work}/samples"
                ARGS --run "${work}/train-run" --n 3 --seed 2 --out "${work}/samples"
                REGEX "wrote 3 random shapes" COUNT_DIR "${work}/samples" COUNT 5)
arapd_data_test(interpolate PREFIX sample_ PROGRAM arapd-sample REQUIRES train_run
                CLEAN "${work}/interpolation"
                ARGS --run "${work}/train-run" --interpolate 0 5 --steps 4 --format obj
                     --out "${work}/interpolation"
                REGEX "wrote 4 interpolated shapes" COUNT_DIR "${work}/interpolation" COUNT 5)
arapd_data_test(reconstruct PREFIX sample_ PROGRAM arapd-sample REQUIRES train_run
                CLEAN "${work}/reconstruction"
                ARGS --run "${work}/train-run" --reconstruct 1 --out "${work}/reconstruction"
                REGEX "mean vertex error [0-9.e-]+, max" COUNT_DIR "${work}/reconstruction"
                COUNT 4)
arapd_data_test(bad_index PREFIX sample_ PROGRAM arapd-sample REQUIRES train_run
                ARGS --run "${work}/train-run" --reconstruct 99 --out "${work}/sample-bad"
                EXPECT 2 REGEX "shape index 99 is out of range" ABSENT "${work}/sample-bad")
arapd_data_test(not_a_run PREFIX sample_ PROGRAM arapd-sample
                ARGS --run "${work}/nowhere" --out "${work}/sample-bad"
                EXPECT 2 REGEX "no config.toml" ABSENT "${work}/sample-bad")

# ---- arapd-eval (apps.eval_*): the Table 1 metrics of the tiny run above, its JSON, bad input.
arapd_data_test(runs PREFIX eval_ PROGRAM arapd-eval SETUP eval_json REQUIRES train_run
                CLEAN "${work}/eval.json"
                ARGS --run "${work}/train-run" --samples 12 --et-samples 4 --opt-iterations 10
                     --json "${work}/eval.json"
                REGEX "e_r \\(mm\\) +e_r opt \\(mm\\) +e_t \\(mm\\) +d_W \\(cm\\) +d_W train \\(cm\\) +d_n \\(cm\\) +corr P/S.*train-run \\[stage1\\] +[0-9].*d_W against 2000 fresh shapes.*wrote .*eval\\.json")
add_test(NAME apps.eval_wrote_json COMMAND ${CMAKE_COMMAND} -E cat "${work}/eval.json")
set_tests_properties(apps.eval_wrote_json PROPERTIES FIXTURES_REQUIRED eval_json
                     PASS_REGULAR_EXPRESSION "\"d_W\": {.*\"seconds\".*\"unit\": \"cm\".*\"value\": [0-9]")
arapd_data_test(bad_run PREFIX eval_ PROGRAM arapd-eval
                ARGS --run "${work}/nowhere" --samples 4 --json "${work}/eval-bad.json"
                EXPECT 2 REGEX "arapd-eval: .*nowhere.*no config\\.toml" ABSENT "${work}/eval-bad.json")
arapd_data_test(points_data PREFIX eval_ PROGRAM arapd-eval REQUIRES train_run data_human_points
                ARGS --run "${work}/train-run" --data "${work}/human-points" --samples 4
                EXPECT 2 REGEX "human-points.*kind is \"points\"")
# --compare: one row per run, here the alternating run's final checkpoint against Stage I's.
arapd_data_test(compare PREFIX eval_ PROGRAM arapd-eval REQUIRES train_run train_all
                ARGS --run "${work}/train-all" --compare "${work}/train-run" --samples 6
                     --et-samples 3 --opt-iterations 5
                REGEX "train-all \\[final\\] +[0-9].*\ntrain-run \\[stage1\\] +[0-9]")

# ---- messages (issue 22 item 6): each names the rule, the option or the file ----
arapd_data_test(count_zero_message ARGS make human --count 0 --out "${work}/make-bad"
                EXPECT 2 REGEX "--count: expected a number > 0, got '0'" FORBID "179769"
                ABSENT "${work}/make-bad")
arapd_data_test(bad_set_value PREFIX train_ PROGRAM arapd-train REQUIRES train_data
                ARGS --config "${tiny}" --data "${work}/train-data" --out "${work}/train-bad"
                     --set autoencoder.latent_dim=many
                EXPECT 2 REGEX "override 'autoencoder.latent_dim=many'" FORBID "tiny.toml"
                ABSENT "${work}/train-bad")
arapd_data_test(negative_index PREFIX sample_ PROGRAM arapd-sample REQUIRES train_run
                ARGS --run "${work}/train-run" --interpolate -1 2 --out "${work}/sample-bad"
                EXPECT 2 REGEX "shape index -1: expected an index" ABSENT "${work}/sample-bad")
arapd_data_test(names_checkpoint PREFIX sample_ PROGRAM arapd-sample REQUIRES train_run
                CLEAN "${work}/samples-named"
                ARGS --run "${work}/train-run" --n 1 --out "${work}/samples-named"
                REGEX "model: [^\n]*stage1\\.pt \\(final\\.pt absent")
arapd_data_test(compare_checked_first PREFIX eval_ PROGRAM arapd-eval REQUIRES train_run
                ARGS --run "${work}/train-run" --compare "${work}/nowhere" --samples 4
                EXPECT 2 REGEX "nowhere.*no config\\.toml" FORBID "e_r \\(mm\\)|evaluating")
arapd_data_test(json_checked_first PREFIX eval_ PROGRAM arapd-eval REQUIRES train_run
                ARGS --run "${work}/train-run" --samples 4 --json "${work}/no/such/eval.json"
                EXPECT 2 REGEX "--json .*does not exist" FORBID "e_r \\(mm\\)|evaluating")

# ---- the fault suite (issue 22; tests/apps/fault_suite.sh): full and read-only disks, kill -9
# in every long phase, concurrent runs of one folder. The disk cases need root (tmpfs) and are
# skipped without it.
set(fault_cases disk_full_train_first disk_full_train_later disk_full_export disk_full_data
    disk_full_sample disk_full_eval disk_full_report read_only kill_stage_II kill_stage_III
    kill_eval kill_sample concurrent_resume concurrent_fresh corrupt_run_json)
foreach(fault IN LISTS fault_cases)
  add_test(NAME apps.fault_${fault}
           COMMAND bash "${CMAKE_CURRENT_SOURCE_DIR}/fault_suite.sh" ${fault}
                   "$<TARGET_FILE_DIR:arapd-train>" "${work}/fault-${fault}" "${work}/train-data"
                   "${work}/train-run" "${tiny}")
  set_tests_properties(apps.fault_${fault} PROPERTIES FIXTURES_REQUIRED "train_data;train_run"
                       SKIP_RETURN_CODE 77 TIMEOUT 300)
endforeach()

# ARAPD_ISA (geometry/core/simd_level.h): an unknown value is refused before any work; the
# bench header names the path in use.
add_test(NAME apps.isa_bad_value COMMAND arapd-sample --run "${work}/train-run" --out "${work}/isa-bad")
set_tests_properties(apps.isa_bad_value PROPERTIES ENVIRONMENT ARAPD_ISA=avx1024
                     FIXTURES_REQUIRED train_run
                     PASS_REGULAR_EXPRESSION "ARAPD_ISA='avx1024': expected generic, avx2 or avx512")
# --cost-matrix S times one S x S matrix (issue 17: the d_W protocol's 2000 x 2000), checked
# against the brute-force reference like every row (--validate).
add_test(NAME apps.bench_cost_matrix_once
         COMMAND arapd-bench --quick --only distances --cost-matrix 7 --validate)
set_tests_properties(apps.bench_cost_matrix_once PROPERTIES
                     PASS_REGULAR_EXPRESSION "chamfer_costmatrix +cpu +7x7 N=2048 once")
add_test(NAME apps.isa_bench_header COMMAND arapd-bench --quick --only percentile)
set_tests_properties(apps.isa_bench_header PROPERTIES ENVIRONMENT ARAPD_ISA=generic
                     PASS_REGULAR_EXPRESSION "# cpu: .*; ISA path generic \\(CPU (generic|avx2|avx512), ARAPD_ISA=generic\\)")

# Issue 15 part 3: a small template with boundaries (assimp's faerie.md2, 366 vertices) trains
# with demo.toml's four pooling levels: the run keeps the levels the template allows and says so.
set(faerie "/usr/share/assimp/models/MD2/faerie.md2")
arapd_data_test(import_faerie SKIP_UNLESS "${faerie}" SETUP faerie_data
                ARGS import --in "${faerie}" --out "${work}/faerie" --overwrite
                REGEX "wrote 198 shapes \\(mesh, 366 vertices")
arapd_data_test(small_template PREFIX train_ PROGRAM arapd-train SKIP_UNLESS "${faerie}"
                REQUIRES faerie_data CLEAN "${work}/train-faerie"
                ARGS --config "${PROJECT_SOURCE_DIR}/configs/demo.toml" --data "${work}/faerie"
                     --out "${work}/train-faerie" --set autoencoder.epochs=1
                     --set diffusion.epochs=1
                REGEX "mesh hierarchy: the template of 366 vertices allows 1 of the 4 pooling levels.*stage I done")
