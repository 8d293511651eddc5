// The `isospline` executable: subcommands over the core library. Exit codes: 0 success,
// 1 an error (printed as `isospline: error: <what>: <why>`), 2 bad usage.
#include <exception>
#include <iostream>
#include <new>

#include "commands.h"
#include "isospline/core/error.h"
#include "isospline/volume/itk/itk_reader.h"
#include "../view/view_command.h"  // the viewer front end's registration only (layout_test.py)

int main(int argc, char** argv) {
  // NIfTI, MetaImage and DICOM readers live in isospline_itk; install them into loadVolume().
  isospline::registerItkReaders();
  CLI::App app{"isospline: exact cubic B-spline isosurface ray tracing of volume data", "isospline"};
  app.set_version_flag("--version", std::string("isospline ") + ISOSPLINE_VERSION);
  app.require_subcommand(1);
  app.fallthrough(false);

  isospline::cmd::addInfoCommand(app);
  isospline::cmd::addGenerateCommand(app);
  isospline::cmd::addConvertCommand(app);
  isospline::cmd::addProbeCommand(app);
  isospline::cmd::addRenderCommand(app);
  isospline::cmd::addMeshCommand(app);
  isospline::cmd::addCompareCommand(app);
  isospline::view::addViewCommand(app);

  try {
    app.parse(argc, argv);
  } catch (const CLI::CallForHelp& e) {
    return app.exit(e);
  } catch (const CLI::CallForAllHelp& e) {
    return app.exit(e);
  } catch (const CLI::CallForVersion& e) {
    return app.exit(e);
  } catch (const CLI::ParseError& e) {
    // CLI11's own codes are 100+; every usage error is 2 for us.
    app.exit(e);
    return 2;
  } catch (const isospline::Error& e) {
    std::cerr << "isospline: error: " << e.what() << '\n';
    return 1;
  } catch (const std::bad_alloc&) {
    std::cerr << "isospline: error: out of memory\n";
    return 1;
  } catch (const std::exception& e) {
    std::cerr << "isospline: error: " << e.what() << '\n';
    return 1;
  }
  return 0;
}
