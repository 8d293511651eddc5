#include "reader_diagnostics.h"

#include <gdcmTrace.h>
#include <itkObject.h>
#include <itkObjectFactory.h>
#include <itkOutputWindow.h>

#include <sstream>

#include "isospline/core/error.h"

namespace isospline {

namespace {

std::mutex& readerMutex() {
  static std::mutex m;
  return m;
}

// ITK's output window, replaced by one that keeps what it is given instead of printing it.
// Written to only while readerMutex() is held (ITK reports from the reading thread).
class CollectingOutputWindow : public itk::OutputWindow {
 public:
  ITK_DISALLOW_COPY_AND_MOVE(CollectingOutputWindow);
  using Self = CollectingOutputWindow;
  using Superclass = itk::OutputWindow;
  using Pointer = itk::SmartPointer<Self>;
  itkNewMacro(Self);
  itkTypeMacro(CollectingOutputWindow, itk::OutputWindow);

  void DisplayText(const char* text) override {
    if (text != nullptr && collected.empty()) collected = text;
  }
  // Debug output is not a diagnosis of the file.
  void DisplayDebugText(const char*) override {}

  std::string collected;

 protected:
  CollectingOutputWindow() = default;
  ~CollectingOutputWindow() override = default;
};

CollectingOutputWindow& itkWindow() {
  static CollectingOutputWindow::Pointer window = [] {
    auto w = CollectingOutputWindow::New();
    itk::OutputWindow::SetInstance(w);
    return w;
  }();
  return *window;
}

std::ostringstream& gdcmStream() {
  static std::ostringstream stream;
  return stream;
}

// ITK's messages span lines ("WARNING: In file, line N\nClass (0x...): text\n\n"): keep the text.
std::string lastNonEmptyLine(const std::string& text) {
  std::istringstream in(text);
  std::string line, last;
  while (std::getline(in, line))
    if (line.find_first_not_of(" \t\r") != std::string::npos) last = line;
  const auto colon = last.find("): ");
  return colon == std::string::npos ? last : last.substr(colon + 3);
}

}  // namespace

ReaderDiagnostics::ReaderDiagnostics(std::string path) : lock_(readerMutex()), path_(std::move(path)) {
  itkWindow().collected.clear();
  itk::Object::GlobalWarningDisplayOn();
  gdcmStream().str("");
  gdcmStream().clear();
  gdcm::Trace::SetWarningStream(gdcmStream());
  gdcm::Trace::SetErrorStream(gdcmStream());
  gdcm::Trace::WarningOn();
  gdcm::Trace::ErrorOn();
  gdcm::Trace::DebugOff();
}

ReaderDiagnostics::~ReaderDiagnostics() {
  // Outside a read nothing of ITK's or GDCM's is expected; keep them quiet rather than print
  // messages that no one turns into errors.
  itk::Object::GlobalWarningDisplayOff();
  gdcm::Trace::WarningOff();
  gdcm::Trace::ErrorOff();
}

void ReaderDiagnostics::throwIfReported() { throwIfReported(path_); }

void ReaderDiagnostics::throwIfReported(const std::string& file) {
  const std::string itkText = itkWindow().collected;
  const std::string gdcmText = gdcmStream().str();
  itkWindow().collected.clear();
  gdcmStream().str("");
  if (!itkText.empty()) throw Error(file, "ITK: " + lastNonEmptyLine(itkText));
  if (!gdcmText.empty()) throw Error(file, "GDCM: " + lastNonEmptyLine(gdcmText));
}

}  // namespace isospline
